"""`python -m protocols.figure results/`: the study's 4 x 4 figure, from trials.csv alone.

Rows: success rate, speed on or over the obstacle, speed of the last two
steps before it, last-step placement; columns: slopes, drop-offs, gaps,
bridges. One curve per controller against difficulty (0..1, bottom axis;
the natural unit on the top axis), with a 95 % band: Wilson for success,
percentile bootstrap of the mean (1000 resamples, seeded) for the others.
Every trial with a defined value counts, whatever its outcome. Trials at
the same difficulty are pooled whatever run or size they came from.
Writes figure.png and figure.pdf into the results directory.

  python -m protocols.figure study/ [--controllers a,b,...] [--name figure]

`--controllers` draws those alone, in that order (legend and colours);
`--name` is the files' stem, so a directory can hold several figures.
"""
import argparse
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # pylint: disable=wrong-import-position
import numpy as np  # pylint: disable=wrong-import-position

from protocols import measures, tables  # pylint: disable=wrong-import-position

COLUMNS = (("slope", "Slopes"), ("dropoff", "Drop-offs"), ("gap", "Gaps"), ("bridge", "Bridges"))
ROWS = (("success", "success rate"),
        ("speed_on_obstacle", "speed on / over\nobstacle (m/s)"),
        ("approach_speed", "speed, last 2 steps\nbefore it (m/s)"),
        ("last_step_placement", "last-step placement\n(toe - edge, m)"))
NATURAL_LABEL = {"slope": "slope angle (deg)", "dropoff": "drop height (m)",
                 "gap": "gap width (m)", "bridge": "bridge width (m)"}
BOOTSTRAP_SEED = 0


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
      if measure == "success":
        rate = measures.success_rate(r["outcome"] for r in members)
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
  if abs(slope) < 1e-12:
    return
  top = ax.secondary_xaxis("top", functions=(lambda x: offset + slope * x,
                                             lambda v: (v - offset) / slope))
  top.set_xlabel(NATURAL_LABEL[apparatus], fontsize=8)
  top.tick_params(labelsize=7)


def draw(directory, formats=("png", "pdf"), controllers=None, name="figure"):
  """Draws the figure from directory/trials.csv; returns the paths written.

  `controllers` (names) draws only those, in that order; default: every
  controller, sorted.
  Raises:
    ValueError: if a named controller has no trials there.
  """
  rows = tables.read_trials(os.path.join(directory, "trials.csv"))
  rng = np.random.default_rng(BOOTSTRAP_SEED)
  if controllers is None:
    controller_names = sorted({r["controller"] for r in rows})
  else:
    controller_names = list(controllers)
    missing = sorted(set(controller_names) - {r["controller"] for r in rows})
    if missing:
      raise ValueError(f"no trials of {', '.join(missing)} in {directory}")
    rows = [r for r in rows if r["controller"] in set(controller_names)]
  colours = {n: plt.cm.tab10(i % 10) for i, n in enumerate(controller_names)}
  figure, axes = plt.subplots(len(ROWS), len(COLUMNS), figsize=(14, 12), sharex=True,
                              squeeze=False)
  for j, (apparatus, title) in enumerate(COLUMNS):
    mine = [r for r in rows if r["apparatus"] == apparatus]
    for i, (measure, label) in enumerate(ROWS):
      ax = axes[i, j]
      ax.set_xlim(0, 1)
      ax.grid(alpha=0.3)
      if i == 0:
        ax.set_title(title, pad=28)
        ax.set_ylim(-0.03, 1.03)
        _natural_axis(ax, mine, apparatus)
      if j == 0:
        ax.set_ylabel(label)
      if i == len(ROWS) - 1:
        ax.set_xlabel("difficulty")
      if measure == "last_step_placement":
        ax.axhline(0.0, color="k", lw=0.8)
      if not mine:
        ax.text(0.5, 0.5, "no trials", ha="center", va="center", transform=ax.transAxes,
                color="0.5")
        continue
      drawn = curves(mine, measure, rng)
      for controller in (n for n in controller_names if n in drawn):
        d, value, lo, hi = drawn[controller]
        ax.plot(d, value, color=colours[controller], lw=1.5, label=controller)
        ax.fill_between(d, lo, hi, color=colours[controller], alpha=0.2, lw=0)
  handles = [plt.Line2D([], [], color=colours[n], lw=2) for n in controller_names]
  if handles:
    # Four to a row: eight long names in one row run off the page.
    figure.legend(handles, controller_names, loc="lower center", ncol=min(4, len(handles)),
                  frameon=False)
  legend_rows = max(1, -(-len(handles) // 4))
  figure.tight_layout(rect=(0, 0.025 + 0.02 * legend_rows, 1, 1))
  paths = []
  for extension in formats:
    path = os.path.join(directory, f"{name}.{extension}")
    figure.savefig(path, dpi=150)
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
  if not os.path.exists(os.path.join(args.results, "trials.csv")):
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
