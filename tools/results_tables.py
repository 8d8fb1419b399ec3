"""The study's measures as Markdown tables, from a results directory's trials.csv.

  python tools/results_tables.py study/ [--bands 5] [--base framework_blind] > tables.md

One table per procedure: for each controller and difficulty band, the
trials, success with its 95% Wilson interval, and the means (95% bootstrap
intervals, seeded) of speed on the obstacle, speed of the last two steps,
last-step placement and the last step length before the edge (every trial
with a value, whatever its outcome, as the figure counts them). Then, with
`--base`, for each procedure: every other controller's success pooled over
the levels where the base succeeds in under half of its trials, beside the
base's own over the same levels (the issue's test of a single-test
controller against its blind base). For docs/results.md; the numbers come
from the CSV alone.
"""
import argparse
import math
import os
import sys

import numpy as np

from protocols.trials import measures, tables
from protocols.storage import pack

MEASURES = (("speed_on_obstacle", "on/over m/s"), ("approach_speed", "last 2 steps m/s"),
            ("last_step_placement", "placement m"), ("step_length_1", "last step m"))


def _interval(values, rng):
  mean, lo, hi = measures.bootstrap_mean_interval(values, rng)
  return "" if math.isnan(mean) else f"{mean:.2f} [{lo:.2f}, {hi:.2f}]"


def table(rows, procedure, bands, rng):
  """The Markdown table of one procedure's rows."""
  mine = [r for r in rows if r["procedure"] == procedure]
  unit = mine[0]["natural_unit"] if mine else ""
  out = [f"| controller | difficulty ({unit}) | trials | success % [95% CI] | "
         + " | ".join(label for _, label in MEASURES) + " |",
         "|---" * (4 + len(MEASURES)) + "|"]
  groups = {}
  for row in mine:
    band = min(int(row["difficulty"] * bands), bands - 1)
    groups.setdefault((row["controller"], band), []).append(row)
  for (controller, band), members in sorted(groups.items()):
    rate = measures.success_rate(r["outcome"] for r in members)
    naturals = [r["natural_value"] for r in members]
    span = f"{band / bands:.1f}-{(band + 1) / bands:.1f} ({min(naturals):.3g}-{max(naturals):.3g})"
    cells = [_interval([r[m] for r in members], rng) for m, _ in MEASURES]
    out.append(f"| {controller} | {span} | {rate.trials} | {100 * rate.rate:.0f} "
               f"[{100 * rate.lo:.0f}, {100 * rate.hi:.0f}] | " + " | ".join(cells) + " |")
  return "\n".join(out)


def pooled_where_base_fails(rows, procedure, base):
  """{controller: (successes, trials, Rate)} over the levels of `procedure`
  where `base` crossed in under half its trials; the levels themselves."""
  mine = [r for r in rows if r["procedure"] == procedure]
  by_level = {}
  for r in mine:
    by_level.setdefault((r["levels"], r["level_index"]), []).append(r)
  hard = sorted(key for key, members in by_level.items()
                if (lambda own: own and 2 * sum(r["outcome"] == "success" for r in own) < len(own))(
                    [r for r in members if r["controller"] == base]))
  pooled = {}
  for key in hard:
    for r in by_level[key]:
      pooled.setdefault(r["controller"], []).append(r["outcome"])
  return {c: measures.success_rate(o) for c, o in sorted(pooled.items())}, hard


def comparison(rows, procedure, base):
  """The Markdown lines of `pooled_where_base_fails`."""
  rates, hard = pooled_where_base_fails(rows, procedure, base)
  if not hard:
    return f"{base} crossed at least half its trials at every level of {procedure}."
  members = [r for r in rows if r["procedure"] == procedure
             and (r["levels"], r["level_index"]) in set(hard)]
  naturals = sorted({r["natural_value"] for r in members})
  lines = [f"Levels where {base} crossed under half its trials: {len(hard)} "
           f"({naturals[0]:.3g}-{naturals[-1]:.3g} {members[0]['natural_unit']}; "
           "not necessarily contiguous).", "",
           "| controller | crossed | trials | success % [95% CI] |", "|---|---|---|---|"]
  for controller, rate in rates.items():
    lines.append(f"| {controller} | {rate.successes} | {rate.trials} | {100 * rate.rate:.0f} "
                 f"[{100 * rate.lo:.0f}, {100 * rate.hi:.0f}] |")
  return "\n".join(lines)


def main(argv=None):
  parser = argparse.ArgumentParser(prog="python tools/results_tables.py",
                                   description=__doc__.splitlines()[0])
  parser.add_argument("results")
  parser.add_argument("--bands", type=int, default=5)
  parser.add_argument("--base", default=None,
                      help="a controller name: pool the others where it crosses under half")
  args = parser.parse_args(argv)
  try:
    path = pack.trials_table(args.results)
  except ValueError as error:
    parser.error(str(error))
  if not os.path.exists(path):
    parser.error(f"no trials.csv in {args.results}")
  rows = tables.read_trials(path)
  for procedure in sorted({r["procedure"] for r in rows}):
    rng = np.random.default_rng(0)  # per table: another procedure's rows change nothing
    print(f"### {procedure}\n\n{table(rows, procedure, args.bands, rng)}\n")
    if args.base:
      print(comparison(rows, procedure, args.base) + "\n")
  return 0


if __name__ == "__main__":
  sys.exit(main())
