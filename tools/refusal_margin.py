"""How near did any trial come to the stand-still refusal (protocols.trials.outcomes)?

  python tools/refusal_margin.py study/ [--window 2.0]

Trials written before the refusal existed were judged without it. Its rule
(the pelvis advancing less than Criteria.still_speed x still_time in
still_time s before the near edge) would have changed a success or a fall
only if the robot had stood still like that on the way. trials.csv keeps no
pelvis path, but the footfalls bound it: the pelvis stays over its stance
feet, within about half a step of their midpoint. So for each trial this
takes the midpoint of the latest left and right touchdowns, every control
step from the start until that midpoint reaches the near edge (or the trial
ends), and reports the least it advanced over any `window` seconds. Far
above still_speed x still_time (0.2 m) everywhere, no trial was near a
refusal. Reads RESULTS/footfalls.csv, or the packed RESULTS/footfalls/.
"""
import argparse
import csv
import glob
import gzip
import math
import os
import sys

import numpy as np

from protocols.trials import outcomes, tables
from protocols.storage import pack

KEY = ("procedure", "levels", "level_index", "controller", "trial_index")
DT = 0.02  # s, the control step


def footfall_files(results):
  """The footfall tables of a results directory: plain or packed."""
  plain = os.path.join(results, "footfalls.csv")
  if os.path.exists(plain):
    return [plain]
  return sorted(glob.glob(os.path.join(results, tables.PACKED_FOOTFALLS, "*.csv.gz")))


def read_footfalls(results):
  """{trial key: {foot: (touchdown times, x)}} (touchdown order), and
  {trial key: near edge x}."""
  feet, near = {}, {}
  for path in footfall_files(results):
    with (gzip.open(path, "rt", newline="") if path.endswith(".gz")
          else open(path, newline="")) as f:
      for row in csv.DictReader(f):
        key = tuple(row[k] for k in KEY)
        near[key] = float(row["toe_x"]) - float(row["toe_to_near_edge"])
        feet.setdefault(key, {}).setdefault(row["foot"], []).append(
            (float(row["touchdown_time"]), int(row["footfall_index"]), float(row["x"])))
  for trial in feet.values():
    for foot, touchdowns in trial.items():
      touchdowns.sort()
      trial[foot] = (np.array([t for t, _, _ in touchdowns]),
                     np.array([x for _, _, x in touchdowns]))
  return feet, near


def stance_midpoints(feet, end_time):
  """The stance feet's midpoint x at every control step up to end_time: the
  mean of each foot's latest touchdown x (one foot's alone before the
  other's first)."""
  grid = np.arange(int(round(end_time / DT)) + 1) * DT
  latest = []
  for times, x in feet.values():
    index = np.searchsorted(times, grid + 1e-9, side="right") - 1
    latest.append(np.where(index >= 0, x[np.maximum(index, 0)], np.nan))
  latest = np.array(latest)
  known = np.isfinite(latest)
  with np.errstate(invalid="ignore"):
    return np.where(known.any(axis=0), np.nansum(latest, axis=0) / known.sum(axis=0), np.nan)


def least_advance(feet, near, end_time, window):
  """The least the stance midpoint advanced in `window` s before the near
  edge (inf if the trial reached the edge or ended sooner)."""
  midpoint = stance_midpoints(feet, end_time)
  reached = np.nonzero(midpoint >= near)[0]
  stop = reached[0] if reached.size else midpoint.size - 1
  n = int(round(window / DT))
  if stop < n:
    return math.inf
  return float(np.nanmin(midpoint[n:stop + 1] - midpoint[:stop + 1 - n]))


def main(argv=None):
  parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
  parser.add_argument("results", help="a results directory (trials.csv, footfalls)")
  parser.add_argument("--window", type=float, default=outcomes.Criteria().still_time)
  args = parser.parse_args(argv)
  criteria = outcomes.Criteria()
  feet, near = read_footfalls(args.results)
  least, checked = {}, 0
  with open(pack.trials_table(args.results), newline="") as f:
    for row in csv.DictReader(f):
      key = tuple(row[k] for k in KEY)
      if key in feet:
        checked += 1
        advance = least_advance(feet[key], near[key], float(row["end_time"]), args.window)
        name = row["controller"]
        least[name] = min(least.get(name, (math.inf, key)), (advance, key))
  limit = criteria.still_speed * args.window
  print(f"least stance-midpoint advance in {args.window:g} s before the near edge, "
        f"{checked} trials (a refusal: pelvis under {limit:g} m)")
  for name, (advance, key) in sorted(least.items()):
    print(f"{name:<32} {advance:6.3f} m   {' '.join(key)}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
