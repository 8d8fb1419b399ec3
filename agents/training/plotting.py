"""The learning-curve PNG beside a run's metrics CSV, and the one way the
project writes a figure (`save_figure`)."""

import io
import math

import matplotlib

matplotlib.use('Agg')  # No display on training machines.
import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top
from PIL import Image  # pylint: disable=g-import-not-at-top

from agents.training import loggers

# Colours a PNG keeps. A plot holds a few dozen colours and their
# anti-aliased blends; a palette of 256 draws it as the RGBA file does, in
# a third of the bytes (study/figure.png: 1.16 -> 0.34 MB), and every
# redrawn figure stays in the repository's history.
PNG_COLOURS = 256


def save_figure(figure, path: str, dpi: int) -> None:
  """Writes `figure` to `path` in the format its extension names; a PNG as a
  256-colour palette image, the same bytes for the same figure."""
  if not path.endswith('.png'):
    figure.savefig(path, dpi=dpi)
    return
  buffer = io.BytesIO()
  figure.savefig(buffer, format='png', dpi=dpi)
  buffer.seek(0)
  with Image.open(buffer) as image:
    palette = image.convert('RGB').quantize(colors=PNG_COLOURS,
                                            method=Image.Quantize.FASTOCTREE)
  palette.save(path, format='PNG', optimize=True, dpi=(dpi, dpi))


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
  save_figure(figure, png_path, dpi=100)
  plt.close(figure)


def read_success(episodes_path: str) -> dict:
  """{terrain: (samples, rate per iteration, [rate per difficulty bin per
  iteration])} from a run's episodes.jsonl ('success' entries)."""
  import json  # pylint: disable=import-outside-toplevel
  curves = {}
  with open(episodes_path) as f:
    for line in f:
      try:
        record = json.loads(line)
      except json.JSONDecodeError:
        continue  # a line torn by a crash
      for terrain, entry in (record.get('success') or {}).items():
        samples, rates, bins = curves.setdefault(terrain, ([], [], []))
        samples.append(record['samples'])
        rates.append(math.nan if entry['rate'] is None else entry['rate'])
        bins.append([c / n if n else math.nan for n, c in entry['bins']])
  return curves


def plot_success_curve(episodes_path: str, png_path: str, title: str = '',
                       smooth: int = 5) -> bool:
  """Training crossings per terrain against samples (a moving mean over
  `smooth` iterations), and per difficulty bin; False if none recorded."""
  curves = read_success(episodes_path)
  if not curves:
    return False
  figure, axes = plt.subplots(len(curves), 1, figsize=(7, 2.6 * len(curves) + 0.6),
                              sharex=True, squeeze=False)

  def moving(values):
    out = []
    for i in range(len(values)):
      window = [v for v in values[max(0, i - smooth + 1):i + 1] if not math.isnan(v)]
      out.append(sum(window) / len(window) if window else math.nan)
    return out

  for axis, (terrain, (samples, rates, bins)) in zip(axes[:, 0], sorted(curves.items())):
    axis.plot(samples, moving(rates), color='black', linewidth=2, label='all')
    for b in range(len(bins[0])):
      low, high = b / len(bins[0]), (b + 1) / len(bins[0])
      axis.plot(samples, moving([row[b] for row in bins]), linewidth=1,
                label=f'difficulty {low:.1f}-{high:.1f}')
    axis.set_ylim(-0.05, 1.05)
    axis.set_ylabel(f'{terrain}: crossed')
    axis.grid(alpha=0.3)
  axes[0, 0].legend(fontsize=7, ncol=3, loc='lower left')
  axes[0, 0].set_title(title or 'training crossings')
  axes[-1, 0].set_xlabel('samples (control steps)')
  figure.tight_layout()
  save_figure(figure, png_path, dpi=100)
  plt.close(figure)
  return True
