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


def plot_learning_curve(csv_path: str, png_path: str, title: str = '',
                        x: str = 'samples', boundaries=()) -> None:
  """Episode return and episode length against samples, one panel each.

  `x` names the column of samples; `boundaries` holds (samples, label) of
  curriculum stages, drawn as labelled vertical lines.
  """
  rows = loggers.read_csv(csv_path)
  samples = _column(rows, x)
  figure, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
  panels = [('episode_return', 'episode return'),
            ('episode_length', 'episode length (steps)')]
  for axis, (name, label) in zip(axes, panels):
    axis.plot(samples, _column(rows, name), marker='.', linewidth=1)
    axis.set_ylabel(label)
    axis.grid(alpha=0.3)
    for start, _ in boundaries:
      axis.axvline(start, color='grey', linestyle='--', linewidth=0.8)
  for start, name in boundaries:
    axes[0].annotate(name, (start, 1.0), xycoords=('data', 'axes fraction'),
                     xytext=(3, -12), textcoords='offset points', fontsize=7)
  axes[-1].set_xlabel('samples (control steps)')
  axes[0].set_title(title or 'learning curve')
  figure.tight_layout()
  figure.savefig(png_path, dpi=100)
  plt.close(figure)
