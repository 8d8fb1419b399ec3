"""QUEST+ against the sweep: its threshold after <= 40 trials beside the sweep's fit (issue 32).

  python tools/quest_validation.py [--pairs slopes:framework_blind,gaps:visual_multi,...]
      [--trials 40] [--out DIR] [--study study]

Runs `--procedure quest` (protocols.trials.quest, the real world) on each
obstacle:controller pair, default framework_blind and visual_multi on each
of the four obstacles, each pair in its own results directory under --out
(resumable: a rerun skips what is done), and prints a markdown table: QUEST+'s
67 % and 50 % thresholds (posterior mean, 95 % credible interval) beside
the sweep's fitted 67 % threshold (95 % bootstrap interval) read from
STUDY/thresholds.csv, their difference, and whether the sweep's estimate
lies in QUEST+'s interval. Writes nothing outside --out; keep it out of
study/ and results/.
"""
import argparse
import csv
import math
import os
import sys

os.environ.setdefault("MUJOCO_GL", "disable")

CONTROLLERS = ("framework_blind", "visual_multi")
OBSTACLES = ("slopes", "dropoffs", "gaps", "bridges")
TWO_THIRDS = 2.0 / 3.0


def default_pairs():
  return [(o, c) for o in OBSTACLES for c in CONTROLLERS]


def parse_pairs(text):
  """[(obstacle, controller)] from 'obstacle:controller,...'."""
  pairs = []
  for item in text.split(","):
    obstacle, _, controller = item.strip().partition(":")
    if obstacle not in OBSTACLES or not controller:
      raise ValueError(f"a pair is obstacle:controller with obstacle in {OBSTACLES}, got {item!r}")
    pairs.append((obstacle, controller))
  return pairs


def sweep_thresholds(study):
  """{(controller, obstacle): the sweep's fitted 67 % row} of STUDY/thresholds.csv."""
  with open(os.path.join(study, "thresholds.csv"), newline="") as f:
    return {(r["controller"], r["procedure"]): r for r in csv.DictReader(f)
            if r["method"] == "fit" and abs(float(r["criterion"]) - TWO_THIRDS) < 1e-6
            # success's fit, not go / no-go's (protocols.analyze.response_of)
            and (r.get("response") or "success") == "success"}


def run_pair(obstacle, controller, trials, out, controllers_dir, backend):
  """Runs (or resumes) one QUEST+; returns (trials run, Estimate)."""
  from protocols.trials import controllers as controllers_lib  # pylint: disable=import-outside-toplevel
  from protocols.trials import quest  # pylint: disable=import-outside-toplevel
  procedure = quest.procedure(obstacle, trials=trials)
  refs = controllers_lib.resolve([os.path.join(controllers_dir, controller)])
  extra = dict(backend=backend) if backend else {}
  rows = quest.run([procedure], refs, out, progress=True,
                   argv=["tools/quest_validation.py", obstacle, controller], **extra)
  found = quest.analyse([r["difficulty"] for r in rows],
                        [r["outcome"] == "success" for r in rows], procedure.domain)
  return len(rows), found


def _cell(status, value, lo, hi):
  shown = f"{value:.3f}" if status == "ok" else status
  return f"{shown} [{lo:.3f}, {hi:.3f}]"


HEADER = ("| obstacle | controller | trials | QUEST+ 67 % [95 % cred.] | QUEST+ 50 % "
          "[95 % cred.] | sweep fit 67 % [95 % CI] | QUEST+ - sweep | sweep in cred. |\n"
          "|---|---|---|---|---|---|---|---|")


def table_row(obstacle, controller, n, found, sweep):
  """One markdown row: QUEST+'s thresholds beside the sweep's fitted 67 %."""
  by = {t.criterion: t for t in found.thresholds}
  q67, q50 = by[TWO_THIRDS], by[0.5]
  row = sweep.get((controller, obstacle))
  sweep_cell, difference, inside = "-", "-", "-"
  if row is not None:
    value = float(row["difficulty"]) if row["difficulty"] else math.nan
    sweep_cell = _cell(row["status"], value, float(row["difficulty_lo"]),
                       float(row["difficulty_hi"]))
    if row["status"] == "ok" and q67.status == "ok":
      difference = f"{q67.difficulty - value:+.3f}"
    if row["status"] == "ok":
      inside = "yes" if q67.lo <= value <= q67.hi else "no"
  return (f"| {obstacle} | {controller} | {n} | "
          f"{_cell(q67.status, q67.difficulty, q67.lo, q67.hi)} | "
          f"{_cell(q50.status, q50.difficulty, q50.lo, q50.hi)} | {sweep_cell} | "
          f"{difference} | {inside} |")


def main(argv=None):
  parser = argparse.ArgumentParser(prog="python tools/quest_validation.py",
                                   description=__doc__.splitlines()[0])
  parser.add_argument("--pairs", help="obstacle:controller,... (default: framework_blind and "
                      "visual_multi on each obstacle)")
  parser.add_argument("--trials", type=int, default=40)
  parser.add_argument("--out", default="results/quest_validation")
  parser.add_argument("--study", default="study", help="where thresholds.csv is")
  parser.add_argument("--controllers-dir", default="controllers")
  parser.add_argument("--backend", help="module:function making a scene per level "
                      "(default: protocols.run's, the world)")
  args = parser.parse_args(argv)
  try:
    pairs = parse_pairs(args.pairs) if args.pairs else default_pairs()
    sweep = sweep_thresholds(args.study)
    print(HEADER, flush=True)
    for obstacle, controller in pairs:  # each row as its pair ends: a partial run says what ran
      out = os.path.join(args.out, f"{obstacle}_{controller}")
      n, found = run_pair(obstacle, controller, args.trials, out, args.controllers_dir,
                          args.backend)
      print(table_row(obstacle, controller, n, found, sweep), flush=True)
  except (ValueError, ImportError, OSError) as error:
    parser.exit(2, f"quest_validation: {error}\n")
  return 0


if __name__ == "__main__":
  sys.exit(main())
