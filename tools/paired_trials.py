"""Two controllers on the same trials: where one crosses and the other does not.

  python -m protocols.retire --out study --extract visual_single_dropoffs --to old
  python tools/paired_trials.py study dropoffs visual_single_dropoffs \
      old:visual_single_dropoffs [--levels 10:15]

Each side is a controller NAME in the results directory (the first
argument), or DIR:NAME for another results directory (a retired
controller's rows, extracted, included). Trials are paired by procedure, size, level and trial index, and
must share their seed (the same start): the pair differs only by the
controller. Prints, per level and pooled over --levels: the pairs, each
side's crossings, the discordant pairs (only A, only B) and McNemar's exact
p (two-sided binomial test on the discordant pairs: scipy), then, over the
pooled pairs, how each side's failures ended and the means of the study's
measures. A paired test needs fewer trials than two independent rates: a
change that two Wilson intervals cannot separate may still be clear here.
"""
import argparse
import collections
import math
import os
import sys

import numpy as np
from scipy import stats

from protocols.trials import tables
from protocols.storage import pack

MEASURES = ("approach_speed", "speed_on_obstacle", "last_step_placement", "step_length_1")


def side(spec, default_directory):
  """(results directory, controller name) of a command-line side."""
  directory, sep, name = spec.partition(":")
  if sep and os.path.isdir(directory):
    return directory, name
  return default_directory, spec


def parse_levels(text):
  """The level indices of 'a:b' (a..b-1), 'n' or a comma list of them."""
  levels = set()
  for part in text.split(","):
    first, sep, last = part.partition(":")
    levels.update(range(int(first), int(last)) if sep else (int(first),))
  return levels


def load_side(directory, name, procedure):
  """{(levels, level_index, trial_index): row} of one controller on one procedure."""
  path = pack.trials_table(directory)
  if not os.path.exists(path):
    raise ValueError(f"no trials.csv in {directory}")
  rows = [r for r in tables.read_trials(path)
          if r["controller"] == name and r["procedure"] == procedure]
  if not rows:
    raise ValueError(f"{path} has no {procedure} trials of {name!r}")
  return {(r["levels"], r["level_index"], r["trial_index"]): r for r in rows}


def pairs(a, b, levels=None):
  """The (row A, row B) pairs of the trials both sides ran, in key order.

  Raises:
    ValueError: if a paired trial's seeds differ (not the same trial), or
      there is no pair.
  """
  keys = sorted(set(a) & set(b))
  if levels is not None:
    keys = [k for k in keys if k[1] in levels]
  for key in keys:
    if a[key]["seed"] != b[key]["seed"]:
      raise ValueError(f"trial {key} has seed {a[key]['seed']} on one side and "
                       f"{b[key]['seed']} on the other: not the same trial")
  if not keys:
    raise ValueError("the two sides share no trials (at these levels)")
  return [(a[k], b[k]) for k in keys]


def mcnemar(only_a, only_b):
  """Two-sided exact McNemar p: the discordant pairs against a fair coin."""
  if only_a + only_b == 0:
    return 1.0
  return float(stats.binomtest(only_a, only_a + only_b, 0.5).pvalue)


def counts(paired):
  """(pairs, A crossed, B crossed, only A, only B)."""
  crossed = [(x["outcome"] == "success", y["outcome"] == "success") for x, y in paired]
  return (len(crossed), sum(x for x, _ in crossed), sum(y for _, y in crossed),
          sum(x and not y for x, y in crossed), sum(y and not x for x, y in crossed))


def _mean(values):
  values = [v for v in values if not math.isnan(v)]
  return f"{np.mean(values):.3f} (n={len(values)})" if values else "-"


def report(paired, label_a, label_b):
  """The text report of a list of pairs (see the module)."""
  lines = [f"A = {label_a}", f"B = {label_b}", "",
           f"{'level':>5} {'value':>8} {'pairs':>5} {'A':>4} {'B':>4} {'only A':>6} "
           f"{'only B':>6} {'p':>7}"]
  by_level = collections.defaultdict(list)
  for pair in paired:
    by_level[pair[0]["level_index"]].append(pair)
  for level, members in sorted(by_level.items()):
    n, ca, cb, oa, ob = counts(members)
    lines.append(f"{level:>5} {members[0][0]['natural_value']:>8.3g} {n:>5} {ca:>4} {cb:>4} "
                 f"{oa:>6} {ob:>6} {mcnemar(oa, ob):>7.2g}")
  n, ca, cb, oa, ob = counts(paired)
  lines.append(f"{'all':>5} {'':>8} {n:>5} {ca:>4} {cb:>4} {oa:>6} {ob:>6} "
               f"{mcnemar(oa, ob):>7.2g}")
  lines.append("")
  for label, index in (("A", 0), ("B", 1)):
    ends = collections.Counter(f"{p[index]['end_reason']}"
                               for p in paired if p[index]["outcome"] != "success")
    lines.append(f"{label} failures: " + (", ".join(f"{k} {v}" for k, v in ends.most_common())
                                        or "none"))
  lines.append("")
  lines.append(f"{'measure (pooled pairs)':<24} {'A':>16} {'B':>16}")
  for measure in MEASURES:
    lines.append(f"{measure:<24} {_mean([p[0][measure] for p in paired]):>16} "
                 f"{_mean([p[1][measure] for p in paired]):>16}")
  return "\n".join(lines)


def main(argv=None):
  parser = argparse.ArgumentParser(prog="python tools/paired_trials.py",
                                   description=__doc__.splitlines()[0])
  parser.add_argument("results", help="the results directory NAME sides are read from")
  parser.add_argument("procedure")
  parser.add_argument("a", help="NAME or DIR:NAME")
  parser.add_argument("b", help="NAME or DIR:NAME")
  parser.add_argument("--levels", help="a:b (level indices a..b-1), n, or a comma list of "
                      "them, e.g. 10:13,14 (default: all)")
  args = parser.parse_args(argv)
  levels = None
  if args.levels:
    try:
      levels = parse_levels(args.levels)
    except ValueError:
      parser.error(f"--levels is a:b[,c,d:e...], got {args.levels!r}")
  try:
    sides = [side(s, args.results) for s in (args.a, args.b)]
    a, b = (load_side(d, n, args.procedure) for d, n in sides)
    paired = pairs(a, b, levels)
  except ValueError as error:
    parser.exit(2, f"paired_trials: {error}\n")
  print(report(paired, *(f"{n} ({d})" for d, n in sides)))
  return 0


if __name__ == "__main__":
  sys.exit(main())
