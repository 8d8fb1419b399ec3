"""One training run read as an arm of a recipe search (issue 29).

  python tools/arm_summary.py RUN_DIR [RUN_DIR ...] [--window 6] [--terrain slope]

For each run directory (metrics.csv and episodes.jsonl, as `agents.train`
writes them, or a shipped controller directory): per window of iterations,
the samples reached, training crossings per difficulty bin (0.2 wide) on
the terrain, the mean level of its episodes (from the bins' centres: where a
per-environment curriculum holds them, the terrain level of massively
parallel legged locomotion, which rises as the policy improves), the mean
approx KL, clip fraction, entropy, explained variance,
the actor-gradient cosine of half minibatches (the signal read; blank for
runs logged before it existed) and samples/s. Prints markdown. Nothing is
written.
"""
import argparse
import csv
import json
import math
import os
import sys

COLUMNS = ("approx_kl", "clip_fraction", "entropy", "explained_variance", "grad_cosine",
           "steps_per_second")


def _mean(values):
  values = [v for v in values if not math.isnan(v)]
  return sum(values) / len(values) if values else math.nan


def _float(text):
  try:
    return float(text)
  except (TypeError, ValueError):
    return math.nan


def read_run(run_dir, terrain):
  """(metrics rows, {iteration: bins [[episodes, crossed], ...]})."""
  metrics_path = os.path.join(run_dir, "metrics.csv")
  episodes_path = os.path.join(run_dir, "episodes.jsonl")
  for path in (metrics_path, episodes_path):
    if not os.path.isfile(path):
      raise FileNotFoundError(f"{path}: not there; is {run_dir} a training run?")
  with open(metrics_path, newline="") as f:
    rows = list(csv.DictReader(f))
  bins = {}
  with open(episodes_path) as f:
    for line in f:
      if line.strip():
        entry = json.loads(line)
        success = entry.get("success", {}).get(terrain)
        if success:
          bins[int(entry["iteration"])] = success["bins"]
  return rows, bins


def mean_level(bins):
  """The mean difficulty of the episodes counted in `bins` (each bin, 1/len
  wide, taken at its centre); NaN where there are none."""
  if not bins:
    return math.nan
  episodes = sum(n for n, _ in bins)
  width = 1 / len(bins)
  return (sum(n * (i + 0.5) * width for i, (n, _) in enumerate(bins)) / episodes
          if episodes else math.nan)


def window_rows(rows, bins, window):
  """One summary dict per window of `window` iterations."""
  out = []
  for start in range(0, len(rows), window):
    part = rows[start:start + window]
    summary = {"iterations": f"{part[0]['iteration']}-{part[-1]['iteration']}",
               "samples": int(float(part[-1]["samples"]))}
    for column in COLUMNS:
      summary[column] = _mean([_float(r.get(column)) for r in part])
    totals = None
    for row in part:
      for i, (episodes, crossed) in enumerate(bins.get(int(row["iteration"]), [])):
        totals = totals or [[0, 0] for _ in range(5)]
        totals[i][0] += episodes
        totals[i][1] += crossed
    summary["bins"] = totals
    summary["level"] = mean_level(totals)
    out.append(summary)
  return out


def markdown(run_dir, summaries):
  head = ("| iterations | samples | crossed 0-0.2 | 0.2-0.4 | 0.4-0.6 | mean level | KL | clip "
          "| entropy | expl. var. | grad cosine | samples/s |")
  lines = [f"**{run_dir}**", "", head, "|" + "---|" * (head.count("|") - 1)]
  for s in summaries:
    cells = [s["iterations"], f"{s['samples'] / 1e6:.2f} M"]
    for i in range(3):
      if s["bins"] and s["bins"][i][0]:
        episodes, crossed = s["bins"][i]
        cells.append(f"{crossed}/{episodes} = {100 * crossed / episodes:.0f}%")
      else:
        cells.append("")
    cells.append("" if math.isnan(s["level"]) else f"{s['level']:.3f}")
    for column, digits in zip(COLUMNS, (4, 3, 2, 2, 3, 0)):
      value = s[column]
      cells.append("" if math.isnan(value) else f"{value:.{digits}f}")
    lines.append("| " + " | ".join(cells) + " |")
  return "\n".join(lines)


def main(argv=None):
  parser = argparse.ArgumentParser(prog="python tools/arm_summary.py",
                                   description=__doc__.splitlines()[0])
  parser.add_argument("runs", nargs="+")
  parser.add_argument("--window", type=int, default=6)
  parser.add_argument("--terrain", default="slope")
  args = parser.parse_args(argv)
  if args.window < 1:
    parser.error("--window must be >= 1")
  for run_dir in args.runs:
    try:
      rows, bins = read_run(run_dir, args.terrain)
    except (OSError, ValueError, KeyError) as error:
      parser.exit(2, f"{parser.prog}: error: {error}\n")
    print(markdown(run_dir, window_rows(rows, bins, args.window)) + "\n")
  return 0


if __name__ == "__main__":
  sys.exit(main())
