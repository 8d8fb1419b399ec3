"""`python -m protocols.carpet RESULTS_DIR`: gait carpets, touchdowns around the near edge.

  python -m protocols.carpet results/ --procedure gaps --controller blind --level 5
      [--trial 2] [--levels N] [--before 4] [--after 2] --out carpet.png

A top view of where the feet came down in the last steps before the near
edge and the first steps past it (footfalls.csv's steps_from_edge: -1 is the
last before, +1 the first on or beyond), left and right feet told apart:
one trial, with its steps numbered and joined in order, or every trial of a
level overlaid, each step number written at its mean position. Each
touchdown is the foot's centre, with a tick to its toe (the point the
placement measures use); a touchdown over the pit is a cross. The standing
pose's initial contacts are not steps and are left out.

The outline comes from the tables, not from a second copy of the geometry:
  near edge: toe_x - toe_to_near_edge of any footfall (footfalls.csv);
  a bridge walkway's lateral edges: y - walkway_margin and y + walkway_margin
    (footfalls.csv) give, over all footfalls of the level, the lower edge
    as their least and the upper as their greatest value, exactly when some
    footfall was nearer each edge (otherwise the walkway drawn is narrower);
  far edge: where trials.csv's natural value fixes it (a gap: near edge +
    gap width; a drop-off: the near edge); a slope's or bridge's far end is
    not in the tables and is not drawn.
"""
import argparse
import csv
import dataclasses
import os
import sys
from typing import Optional, Tuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # pylint: disable=wrong-import-position
import numpy as np  # pylint: disable=wrong-import-position

from agents.training import plotting  # pylint: disable=wrong-import-position
from protocols.trials import procedures  # pylint: disable=wrong-import-position
from protocols.storage import pack  # pylint: disable=wrong-import-position

FEET_COLOURS = {"left": "#1f77b4", "right": "#d62728"}
# The apparatus's lines in colours of their own, each with its line style: a
# red near edge and a blue far edge read as the right and left feet's.
NEAR_COLOUR, FAR_COLOUR, WALKWAY_COLOUR = "k", "#2ca02c", "0.45"
NEAR_STYLE, FAR_STYLE, WALKWAY_STYLE = "-", "-.", "--"


@dataclasses.dataclass(frozen=True)
class Touchdown:
  """One footfall on the carpet (world frame, m)."""
  trial_index: int
  footfall_index: int
  foot: str
  x: float
  y: float
  toe_x: float
  step: int  # steps_from_edge
  surface: str


@dataclasses.dataclass(frozen=True)
class Outline:
  """The apparatus as far as the tables tell it (see the module docstring)."""
  kind: str
  near_edge_x: float
  far_edge_x: Optional[float] = None
  walkway_y: Optional[Tuple[float, float]] = None


def _read(path):
  with open(path, newline="") as f:
    return [row for row in csv.DictReader(f) if None not in row.values()]


def level_rows(rows, procedure, controller, level, num_levels=None):
  """The rows (footfalls.csv's or trials.csv's, as strings) of one level of
  one procedure (its name, e.g. 'gaps') and controller.

  Raises:
    ValueError: naming what is missing, or when the procedure was run at
      several numbers of levels and `num_levels` does not pick one.
  """
  mine = [r for r in rows if r["procedure"] == procedure]
  if not mine:
    raise ValueError(f"no {procedure!r} rows; there are {sorted({r['procedure'] for r in rows})}")
  names = sorted({r["controller"] for r in mine})
  mine = [r for r in mine if r["controller"] == controller]
  if not mine:
    raise ValueError(f"no {procedure} rows of controller {controller!r}; there are {names}")
  if num_levels is not None:
    mine = [r for r in mine if int(r["levels"]) == num_levels]
  sizes = sorted({int(r["levels"]) for r in mine})
  if len(sizes) > 1:
    raise ValueError(f"{procedure} was run at {sizes} levels: pick one with --levels")
  mine = [r for r in mine if int(r["level_index"]) == level]
  if not mine:
    raise ValueError(f"no {procedure} rows of {controller!r} at level {level}")
  return mine


def touchdowns(rows, trial_index=None, before=4, after=2):
  """The Touchdowns of footfall rows (strings) whose steps_from_edge is in
  [-before, -1] or [1, after], initial contacts left out; of one trial if
  `trial_index` is given. In (trial, footfall) order.

  Raises:
    ValueError: for before or after < 0, or a trial with no footfalls.
  """
  if before < 0 or after < 0:
    raise ValueError("--before and --after must not be negative")
  if trial_index is not None:
    rows = [r for r in rows if int(r["trial_index"]) == trial_index]
    if not rows:
      raise ValueError(f"trial {trial_index} has no footfalls at this level")
  found = []
  for r in rows:
    if r["steps_from_edge"] == "" or r["initial"] == "1":
      continue
    step = int(r["steps_from_edge"])
    if -before <= step <= after:
      found.append(Touchdown(int(r["trial_index"]), int(r["footfall_index"]), r["foot"],
                             float(r["x"]), float(r["y"]), float(r["toe_x"]), step,
                             r["surface"]))
  return sorted(found, key=lambda t: (t.trial_index, t.footfall_index))


def outline(footfall_rows, trial_rows=()):
  """The Outline of one level from its footfall rows (all trials: the
  apparatus is the level's) and, for the far edge, its trials.csv rows.

  Raises:
    ValueError: with no footfall rows (there is no near edge to read).
  """
  if not footfall_rows:
    raise ValueError("no footfalls to read the apparatus from")
  kind = footfall_rows[0]["apparatus"]
  near = float(np.median([float(r["toe_x"]) - float(r["toe_to_near_edge"])
                          for r in footfall_rows]))
  walkway = None
  margins = [(float(r["y"]), float(r["walkway_margin"])) for r in footfall_rows
             if r["walkway_margin"] != ""]
  if kind == "bridge" and margins:
    # y - margin is at least the lower edge, equal for a footfall nearer it;
    # y + margin at most the upper edge (margin = min(y - lo, hi - y)).
    walkway = (min(y - m for y, m in margins), max(y + m for y, m in margins))
  far = None
  values = [float(r["natural_value"]) for r in trial_rows if r.get("natural_value", "") != ""]
  if kind == "dropoff":
    far = near
  elif kind == "gap" and values:
    far = near + float(np.median(values))
  return Outline(kind, near, far, walkway)


def draw(path, points, shape, title="", one_trial=False):
  """Draws a carpet of Touchdowns `points` on Outline `shape` to `path`
  (x from the near edge along the bottom, y up)."""
  figure, ax = plt.subplots(figsize=(7.5, 4.0))
  near = shape.near_edge_x
  ax.axvline(0.0, color=NEAR_COLOUR, ls=NEAR_STYLE, lw=1.5, label="near edge")
  if shape.far_edge_x is not None and shape.far_edge_x > near:
    ax.axvline(shape.far_edge_x - near, color=FAR_COLOUR, ls=FAR_STYLE, lw=1.5,
               label="far edge")
    if shape.kind == "gap":
      ax.axvspan(0.0, shape.far_edge_x - near, color="0.85", zorder=0)
  if shape.walkway_y is not None:
    # The walkway starts at the near edge; where it ends is not in the tables.
    end = max([0.5] + [p.x - near + 0.3 for p in points])
    ax.hlines(shape.walkway_y, 0.0, end, color=WALKWAY_COLOUR, lw=1.0, ls=WALKWAY_STYLE,
              label="walkway edges")
  for foot, colour in FEET_COLOURS.items():
    mine = [p for p in points if p.foot == foot]
    for marker, over_pit in (("o", False), ("x", True)):
      chosen = [p for p in mine if (p.surface == "pit") == over_pit]
      if chosen:
        ax.scatter([p.x - near for p in chosen], [p.y for p in chosen], marker=marker, s=28,
                   color=colour, alpha=1.0 if one_trial else 0.6, zorder=3,
                   label=f"{foot}{' (over the pit)' if over_pit else ''}")
    for p in mine:  # the tick to the toe
      ax.plot([p.x - near, p.toe_x - near], [p.y, p.y], color=colour, lw=1.0, alpha=0.7)
  if one_trial:
    ax.plot([p.x - near for p in points], [p.y for p in points], color="0.6", lw=0.6,
            zorder=1)
    for p in points:
      ax.annotate(f"{p.step:+d}", (p.x - near, p.y), textcoords="offset points",
                  xytext=(0, 6), ha="center", fontsize=8, color=FEET_COLOURS[p.foot])
  else:
    for step in sorted({p.step for p in points}):
      group = [p for p in points if p.step == step]
      ax.annotate(f"{step:+d}", (np.mean([p.x for p in group]) - near,
                                 max(p.y for p in group)), textcoords="offset points",
                  xytext=(0, 8), ha="center", fontsize=8, color="k")
  if not points:
    ax.text(0.5, 0.5, "no steps near the edge", transform=ax.transAxes, ha="center",
            color="0.5")
  ax.set_aspect("equal", adjustable="datalim")
  ax.set_xlabel("x from the near edge (m), direction of travel \u2192")
  ax.set_ylabel("y (m)")
  ax.grid(alpha=0.3)
  ax.set_title(title, fontsize=9)
  ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
  figure.tight_layout()
  plotting.save_figure(figure, path, dpi=150)
  plt.close(figure)
  return path


def carpet(directory, procedure, controller, level, out, trial_index=None, num_levels=None,
           before=4, after=2):
  """Reads a results directory and draws one carpet to `out`; returns the
  Touchdowns drawn."""
  path = os.path.join(directory, "footfalls.csv")
  if not os.path.exists(path):
    raise ValueError(f"no footfalls.csv in {directory}")
  rows = level_rows(_read(path), procedure, controller, level, num_levels)
  trials_path = pack.trials_table(directory)
  trial_rows = []
  if os.path.exists(trials_path):
    try:
      trial_rows = level_rows(_read(trials_path), procedure, controller, level,
                              int(rows[0]["levels"]))
    except ValueError:
      trial_rows = []  # the far edge is then not drawn
  points = touchdowns(rows, trial_index, before, after)
  first = rows[0]
  which = f"trial {trial_index}" if trial_index is not None else (
      f"{len({r['trial_index'] for r in rows})} trials overlaid")
  title = (f"{procedure} level {level} of {first['levels']} (d = {float(first['difficulty']):g}),"
           f" {controller}, {which}: steps -{before}..+{after} from the near edge")
  draw(out, points, outline(rows, trial_rows), title, one_trial=trial_index is not None)
  return points


def main(argv=None):
  parser = argparse.ArgumentParser(prog="python -m protocols.carpet",
                                   description=__doc__.split("\n")[0])
  parser.add_argument("results", help="a results directory (footfalls.csv)")
  parser.add_argument("--procedure", required=True, choices=procedures.NAMES)
  parser.add_argument("--controller", required=True, help="the controller's name in the rows")
  parser.add_argument("--level", type=int, required=True, help="level index")
  parser.add_argument("--trial", type=int, help="one trial (default: all of the level)")
  parser.add_argument("--levels", type=int, help="the run's number of levels, if several")
  parser.add_argument("--before", type=int, default=4, help="steps before the edge")
  parser.add_argument("--after", type=int, default=2, help="steps on or past it")
  parser.add_argument("--out", required=True, help="the PNG to write")
  args = parser.parse_args(argv)
  try:
    points = carpet(args.results, args.procedure, args.controller, args.level, args.out,
                    args.trial, args.levels, args.before, args.after)
  except ValueError as error:
    parser.exit(2, f"protocols.carpet: {error}\n")
  print(f"{args.out}: {len(points)} touchdowns")
  return 0


if __name__ == "__main__":
  sys.exit(main())
