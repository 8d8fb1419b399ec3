"""The learning-curve PNG beside a run's metrics CSV."""

import math

import matplotlib

matplotlib.use('Agg')  # No display on training machines.
import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top

from agents import loggers


def _column(rows, name):
  values = []
  for row in rows:
    try:
      values.append(float(row[name]))
    except (KeyError, TypeError, ValueError):
      values.append(math.nan)
  return values


def plot_learning_curve(csv_path: str, png_path: str, title: str = '') -> None:
  """Episode return and episode length against samples, one panel each."""
  rows = loggers.read_csv(csv_path)
  samples = _column(rows, 'samples')
  figure, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
  panels = [('episode_return', 'episode return'),
            ('episode_length', 'episode length (steps)')]
  for axis, (name, label) in zip(axes, panels):
    axis.plot(samples, _column(rows, name), marker='.', linewidth=1)
    axis.set_ylabel(label)
    axis.grid(alpha=0.3)
  axes[-1].set_xlabel('samples (control steps)')
  axes[0].set_title(title or 'learning curve')
  figure.tight_layout()
  figure.savefig(png_path, dpi=100)
  plt.close(figure)
