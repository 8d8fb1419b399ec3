"""`python -m protocols.figure results/`: the study's 4 x 4 figure, from trials.csv alone.

Rows: success rate, speed on or over the obstacle, speed of the last two
steps before it, last-step placement, and, where any controller drawn
refused a trial (outcomes.py), a refusal-rate row (the labs' no-go) under
the success rate; columns: those of slopes, drop-offs, gaps and bridges
that have trials. One curve per controller against
difficulty (0..1, bottom axis; the natural unit on the top axis), each in
its own colour and line style (protocols.analysis.styles), with a 95 % band when
there are at most four curves (more bands hide each other): Wilson for
the rates, percentile bootstrap of the mean (1000 resamples, seeded) for the
others.
Every trial with a defined value counts, whatever its outcome. Trials at
the same difficulty are pooled whatever run or size they came from.
Writes figure.png and figure.pdf into the results directory.

  python -m protocols.figure study/ [--controllers a,b,...] [--name figure]

`--controllers` draws those alone, in that order (the legend's; the first,
the base the others are measured against, is drawn wider; default: the
study's controllers first, framework_blind leading);
`--name` is the files' stem, so a directory can hold several figures.
"""
import argparse
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # pylint: disable=wrong-import-position
import numpy as np  # pylint: disable=wrong-import-position

from agents.training import plotting  # pylint: disable=wrong-import-position
from protocols.trials import measures, tables  # pylint: disable=wrong-import-position
from protocols.storage import pack  # pylint: disable=wrong-import-position
from protocols.analysis import styles as styles_lib  # pylint: disable=wrong-import-position

COLUMNS = (("slope", "Slopes"), ("dropoff", "Drop-offs"), ("gap", "Gaps"), ("bridge", "Bridges"))
ROWS = (("success", "success rate"),
        ("speed_on_obstacle", "speed on / over\nobstacle (m/s)"),
        ("approach_speed", "speed, last 2 steps\nbefore it (m/s)"),
        ("last_step_placement", "last-step placement\n(toe - edge, m)"))
# Drawn only where something was refused: a figure of results without
# refusals stays as it was.
REFUSAL_ROW = ("refused", "refusal rate")
RATES = {"success": "success", "refused": "refused"}  # rate rows: the outcome counted
ROW_HEIGHT = 3.0  # inches
NATURAL_LABEL = {"slope": "slope angle (deg)", "dropoff": "drop height (m)",
                 "gap": "gap width (m)", "bridge": "bridge width (m)"}
BOOTSTRAP_SEED = 0
LEGEND_FONTSIZE = 12
LINE_WIDTH, REFERENCE_WIDTH = 1.6, 2.8


def curves(rows, measure, rng):
  """{controller: (difficulty, value, lo, hi) arrays} for one apparatus's rows."""
  by_controller = {}
  for row in rows:
    by_controller.setdefault(row["controller"], {}).setdefault(
        round(row["difficulty"], 9), []).append(row)
  out = {}
  for controller, levels in sorted(by_controller.items()):
    points = []
    for difficulty, members in sorted(levels.items()):
      if measure in RATES:
        rate = measures.outcome_rate((r["outcome"] for r in members), RATES[measure])
        points.append((difficulty, rate.rate, rate.lo, rate.hi))
      else:
        points.append((difficulty,) + measures.bootstrap_mean_interval(
            [r[measure] for r in members], rng))
    out[controller] = tuple(np.array(column, float) for column in zip(*points))
  return out


def _natural_axis(ax, rows, apparatus):
  """Adds the natural unit on a top axis, from the rows' own (linear) values."""
  d = np.array([r["difficulty"] for r in rows])
  value = np.array([r["natural_value"] for r in rows])
  ok = np.isfinite(value)
  if len(np.unique(d[ok])) < 2:
    return
  slope, offset = np.polyfit(d[ok], value[ok], 1)
  styles_lib.natural_top_axis(ax, slope, offset, NATURAL_LABEL[apparatus])


def figure_rows(rows):
  """The (measure, label) rows drawn for these trials: ROWS, with the
  refusal rate second where any trial was refused."""
  if not any(r["outcome"] == "refused" for r in rows):
    return list(ROWS)
  return [ROWS[0], REFUSAL_ROW] + list(ROWS[1:])


def columns(rows):
  """The (apparatus, title) columns the rows have trials of, in COLUMNS' order;
  all four when there are no rows at all (the empty layout says what is missing)."""
  present = {r["apparatus"] for r in rows}
  return [c for c in COLUMNS if c[0] in present] or list(COLUMNS)


def _panel(ax, drawn, names, styles, bands):
  """One measure's curves, in `names`' order (legend and z order)."""
  for controller in (n for n in names if n in drawn):
    d, value, lo, hi = drawn[controller]
    style = styles[controller]
    ax.plot(d, value, lw=_width(controller, names), label=controller, **style.line())
    if bands:
      ax.fill_between(d, lo, hi, color=style.colour, alpha=0.18, lw=0)


def _width(controller, names):
  """The first controller (the base the others are compared with) is drawn
  wider, under the rest, so that it still shows where a curve lies on it."""
  return REFERENCE_WIDTH if controller == names[0] and len(names) > 1 else LINE_WIDTH


def _legend(figure, names, styles, bands, width_in):
  """Every controller's full name with its colour and line style, under the
  panels; the title says where the bands went."""
  title = ("lines: mean or rate; bands: 95 % interval" if bands else
           f"{len(names)} controllers: lines alone (95 % bands are drawn for "
           f"{styles_lib.BAND_LIMIT} or fewer; pick them with --controllers)")
  # 12 pt: the README shows the figure at about 40 % of its size.
  handles = [styles_lib.handles(styles, [n], lw=_width(n, names) + 0.4)[0] for n in names]
  figure.legend(handles, names, loc="outside lower center",
                ncol=styles_lib.legend_columns(names, width_in, LEGEND_FONTSIZE),
                frameon=False, fontsize=LEGEND_FONTSIZE, title=title, title_fontsize=10)


def draw(directory, formats=("png", "pdf"), controllers=None, name="figure"):
  """Draws the figure from directory/trials.csv; returns the paths written.

  One column per obstacle that has trials. `controllers` (names) draws only
  those, in that order; default: every controller, the study's first
  (styles.order). Bands only for up to styles.BAND_LIMIT controllers.
  Raises:
    ValueError: if a named controller has no trials there.
  """
  rows = tables.read_trials(pack.trials_table(directory))
  rng = np.random.default_rng(BOOTSTRAP_SEED)
  if controllers is None:
    controller_names = styles_lib.order(r["controller"] for r in rows)
  else:
    controller_names = list(dict.fromkeys(controllers))
    missing = sorted(set(controller_names) - {r["controller"] for r in rows})
    if missing:
      raise ValueError(f"no trials of {', '.join(missing)} in {directory}")
    rows = [r for r in rows if r["controller"] in set(controller_names)]
  styles = styles_lib.assign(controller_names)
  bands = len(controller_names) <= styles_lib.BAND_LIMIT
  shown = columns(rows)
  measure_rows = figure_rows(rows)
  # 3.5 inches a column; a single column is widened so the legend's full
  # names and the row labels still fit.
  width = max(7.0, 3.5 * len(shown))
  figure, axes = plt.subplots(len(measure_rows), len(shown),
                              figsize=(width, ROW_HEIGHT * len(measure_rows)), sharex=True,
                              squeeze=False, layout="constrained")
  for j, (apparatus, title) in enumerate(shown):
    mine = [r for r in rows if r["apparatus"] == apparatus]
    for i, (measure, label) in enumerate(measure_rows):
      ax = axes[i, j]
      ax.set_xlim(0, 1)
      ax.grid(alpha=0.3)
      if measure in RATES:
        ax.set_ylim(-0.03, 1.03)
      if i == 0:
        ax.set_title(title, pad=28)
        _natural_axis(ax, mine, apparatus)
      if j == 0:
        ax.set_ylabel(label)
      if i == len(measure_rows) - 1:
        ax.set_xlabel("difficulty")
      if measure == "last_step_placement":
        ax.axhline(0.0, color="k", lw=0.8)
      if not mine:
        ax.text(0.5, 0.5, "no trials", ha="center", va="center", transform=ax.transAxes,
                color="0.5")
        continue
      _panel(ax, curves(mine, measure, rng), controller_names, styles, bands)
  if controller_names:
    _legend(figure, controller_names, styles, bands, width)
  paths = []
  for extension in formats:
    path = os.path.join(directory, f"{name}.{extension}")
    plotting.save_figure(figure, path, dpi=150)
    paths.append(path)
  plt.close(figure)
  return paths


def main(argv=None):
  parser = argparse.ArgumentParser(prog="python -m protocols.figure",
                                   description=__doc__.split("\n")[0])
  parser.add_argument("results", nargs="?", default="results")
  parser.add_argument("--controllers", help="comma-separated controller names, drawn in "
                      "this order (default: all)")
  parser.add_argument("--name", default="figure", help="file stem (default: figure)")
  args = parser.parse_args(argv)
  if not (os.path.exists(os.path.join(args.results, "trials.csv"))
          or os.path.isdir(os.path.join(args.results, tables.PACKED_TRIALS))):
    parser.exit(2, f"protocols.figure: no trials.csv in {args.results}\n")
  if os.sep in args.name or not args.name:
    parser.exit(2, f"protocols.figure: --name is a file stem, not a path: {args.name!r}\n")
  try:
    paths = draw(args.results, controllers=args.controllers.split(",") if args.controllers
                 else None, name=args.name)
  except ValueError as error:
    parser.exit(2, f"protocols.figure: {error}\n")
  for path in paths:
    print(path)
  return 0


if __name__ == "__main__":
  sys.exit(main())
