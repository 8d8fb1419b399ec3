"""`python -m protocols.adjustment RESULTS_DIR [--base framework_blind] [--out DIR]`:
prospective adjustment as a number.

Infants slow down and shorten their steps before an edge they judge risky,
graded by the risk. The study's figure shows this by eye (its third and
fourth rows); this table states it. For each controller and procedure in
RESULTS_DIR/trials.csv, with difficulty cut into BANDS equal bands (the
figure's and `tools/results_tables.py`'s bands):

  risky band    the first band in which the base controller (`--base`,
                the study's framework_blind) crosses under half its trials:
                where a careful walker has reason to adjust;
  speed_change  mean speed over the last two steps before the edge in the
                risky band minus that in the easiest band (m/s; negative:
                it slows before the harder obstacle);
  step_change   the same for the length of the last step before the edge
                (m; negative: it shortens it).

Each comes with a 95 % percentile-bootstrap interval: trials are resampled
within each of the two bands, seeded from --seed, the controller and the
procedure, so reruns give the same file. Trials with no such step (a fall
before the edge) have no value and are left out; n_easy and n_risky say how
many were used. Writes DIR/adjustment.csv (default DIR: RESULTS_DIR).
"""
import argparse
import math
import os
import sys

import numpy as np

from protocols.trials import procedures, tables
from protocols.storage import pack

BANDS = 5
BOOTSTRAP = 2000
SEED = 0
CSV_NAME = "adjustment.csv"
MEASURES = {"speed_change": "approach_speed", "step_change": "step_length_1"}
COLUMNS = ("controller", "procedure", "apparatus", "base", "risky_band", "risky_lo",
           "risky_hi", "risky_natural_lo", "risky_natural_hi", "natural_unit",
           "base_success_risky", "easy_speed", "risky_speed", "speed_change", "speed_change_lo",
           "speed_change_hi", "easy_step", "risky_step", "step_change", "step_change_lo",
           "step_change_hi", "n_easy", "n_risky", "bootstrap", "seed", "note")


def band_of(difficulty, bands=BANDS):
  """The band index of a difficulty in [0, 1] (1.0 falls in the last band)."""
  return min(int(difficulty * bands), bands - 1)


def risky_band(base_rows, bands=BANDS):
  """The first band whose success rate is under one half, or None."""
  for band in range(bands):
    members = [r for r in base_rows if band_of(r["difficulty"], bands) == band]
    if members and sum(r["outcome"] == "success" for r in members) < 0.5 * len(members):
      return band
  return None


def change_with_interval(easy, risky, rng, bootstrap=BOOTSTRAP):
  """mean(risky) - mean(easy) with a 95 % bootstrap interval (NaN if either
  side is empty)."""
  easy, risky = np.asarray(easy, float), np.asarray(risky, float)
  if easy.size == 0 or risky.size == 0:
    return math.nan, math.nan, math.nan
  change = float(risky.mean() - easy.mean())
  draws = (rng.choice(risky, (bootstrap, risky.size)).mean(axis=1)
           - rng.choice(easy, (bootstrap, easy.size)).mean(axis=1))
  low, high = np.percentile(draws, [2.5, 97.5])
  return change, float(low), float(high)


def _values(rows, band, column):
  values = [r[column] for r in rows if band_of(r["difficulty"]) == band]
  return [v for v in values if not math.isnan(v)]


def adjustment_row(rows, base_rows, base, seed=SEED, bootstrap=BOOTSTRAP):
  """One controller x procedure's row (its trials, and the base's)."""
  controller, procedure = rows[0]["controller"], rows[0]["procedure"]
  row = {"controller": controller, "procedure": procedure, "apparatus": rows[0]["apparatus"],
         "base": base, "natural_unit": rows[0]["natural_unit"], "bootstrap": bootstrap,
         "seed": seed}
  band = risky_band(base_rows)
  if band is None or band == 0:
    row["note"] = ("the base crosses at least half of every band" if band is None else
                   "the base crosses under half of the easiest band")
    return row
  members = [r for r in base_rows if band_of(r["difficulty"]) == band]
  naturals = [r["natural_value"] for r in rows if band_of(r["difficulty"]) == band]
  row.update(risky_band=band, risky_lo=band / BANDS, risky_hi=(band + 1) / BANDS,
             risky_natural_lo=min(naturals), risky_natural_hi=max(naturals),
             base_success_risky=sum(r["outcome"] == "success" for r in members) / len(members))
  rng = np.random.default_rng([seed, procedures.stable_word(controller),
                               procedures.stable_word(procedure)])
  for name, column in MEASURES.items():
    easy, risky = _values(rows, 0, column), _values(rows, band, column)
    short = name.split("_")[0]
    row[f"easy_{short}"] = float(np.mean(easy)) if easy else math.nan
    row[f"risky_{short}"] = float(np.mean(risky)) if risky else math.nan
    row[name], row[f"{name}_lo"], row[f"{name}_hi"] = change_with_interval(
        easy, risky, rng, bootstrap)
    if name == "speed_change":
      row["n_easy"], row["n_risky"] = len(easy), len(risky)
  if not row["n_easy"] or not row["n_risky"]:
    row["note"] = "no trial reached the edge in one of the two bands"
  return row


def adjustment_table(rows, base, seed=SEED, bootstrap=BOOTSTRAP):
  """Rows for every controller x procedure that has the base's trials too."""
  groups = {}
  for row in rows:
    groups.setdefault((row["procedure"], row["controller"]), []).append(row)
  missing = sorted({p for p, _ in groups} - {p for p, c in groups if c == base})
  if missing:
    raise ValueError(f"no trials of the base controller {base!r} for {', '.join(missing)}; "
                     "the risky band is defined by its success (choose it with --base)")
  table = []
  for (procedure, controller), members in sorted(groups.items()):
    table.append(adjustment_row(members, groups[(procedure, base)], base, seed, bootstrap))
  return table


def main(argv=None):
  parser = argparse.ArgumentParser(prog="python -m protocols.adjustment",
                                   description=__doc__.splitlines()[0])
  parser.add_argument("results", help="a results directory holding trials.csv")
  parser.add_argument("--base", default="framework_blind",
                      help="the controller whose success defines the risky band")
  parser.add_argument("--out", help="where to write adjustment.csv (default: RESULTS)")
  parser.add_argument("--seed", type=int, default=SEED)
  args = parser.parse_args(argv)
  try:
    path = pack.trials_table(args.results)
    if not os.path.isfile(path):
      parser.exit(2, f"{parser.prog}: error: {path}: no trials.csv there\n")
    table = adjustment_table(tables.read_trials(path), args.base, args.seed)
    out = args.out or args.results
    os.makedirs(out, exist_ok=True)
    tables.write_table(os.path.join(out, CSV_NAME), COLUMNS, table)
  except (ValueError, KeyError, OSError) as error:
    parser.exit(2, f"{parser.prog}: error: {error}\n")
  for row in table:
    if not math.isnan(row.get("speed_change", math.nan)):
      print(f"{row['procedure']:9s} {row['controller']:30s} speed {row['speed_change']:+.3f} "
            f"[{row['speed_change_lo']:+.3f}, {row['speed_change_hi']:+.3f}] m/s  last step "
            f"{row['step_change']:+.3f} [{row['step_change_lo']:+.3f}, "
            f"{row['step_change_hi']:+.3f}] m")
  print(f"wrote {os.path.join(out, CSV_NAME)}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
