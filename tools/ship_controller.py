"""Copies a training run into controllers/NAME as a shipped controller.

  python tools/ship_controller.py runs/blind controllers/blind

Writes checkpoint.npz (the run's latest), metrics.csv and learning_curve.png
(the run's curve), and metadata.json: task, task overrides, config, seed,
samples, iterations, wall time, code version and date, read from the
checkpoint itself (which is verified on the way). Then run
`python -m agents.evaluate controllers/NAME` for evaluation.json.
"""
import json
import os
import shutil
import sys

from agents import checkpoint
from agents import loggers
from agents import plotting
from agents import training


def ship(run_dir, out_dir):
  source = os.path.join(run_dir, "checkpoint.npz")
  metadata = checkpoint.read_metadata(source)  # raises on a bad file, naming it
  os.makedirs(out_dir, exist_ok=True)
  for name in ("checkpoint.npz", "metrics.csv"):
    path = os.path.join(run_dir, name)
    if os.path.exists(path):
      shutil.copyfile(path, os.path.join(out_dir, name) + ".tmp")
      os.replace(os.path.join(out_dir, name) + ".tmp", os.path.join(out_dir, name))
  # A run stopped between checkpoints has metric rows past its checkpoint.
  metrics = os.path.join(out_dir, "metrics.csv")
  rows = [r for r in loggers.read_csv(metrics) if int(r["iteration"]) <= metadata["iterations"]]
  os.remove(metrics)
  writer = loggers.CSVLogger(metrics, training.METRIC_FIELDS)
  for row in rows:
    writer.write(row)
  writer.close()
  plotting.plot_learning_curve(metrics, os.path.join(out_dir, "learning_curve.png"),
                               title=f"{metadata['task']} (seed {metadata['seed']})")
  keep = ("task", "task_overrides", "config", "seed", "samples", "iterations",
          "elapsed_seconds", "code_version", "date", "observation_layout", "blind")
  info = {k: metadata[k] for k in keep if k in metadata}
  info["wall_time_hours"] = round(metadata.get("elapsed_seconds", 0.0) / 3600, 3)
  info["sha256"] = checkpoint.file_sha256(os.path.join(out_dir, "checkpoint.npz"))
  with open(os.path.join(out_dir, "metadata.json"), "w") as f:
    json.dump(info, f, indent=1)
  return info


if __name__ == "__main__":
  if len(sys.argv) != 3:
    sys.exit(__doc__)
  info = ship(*sys.argv[1:])
  print(f"shipped {info['task']}: {info['samples']} samples, {info['iterations']} iterations, "
        f"{info['wall_time_hours']} h")
