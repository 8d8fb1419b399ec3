"""Copies a training run into controllers/NAME as a shipped controller.

  python tools/ship_controller.py runs/blind controllers/blind
  python tools/ship_controller.py --standing runs/blind controllers/blind
  python tools/ship_controller.py --turning runs/stage28 controllers/blind
  python tools/ship_controller.py --heading-hold controllers/blind

Writes checkpoint.npz (the run's latest), metrics.csv (the run's own rows up
to that checkpoint) and metadata.json: task, task overrides, config, seed,
samples, iterations, wall time, code version and date, read from the
checkpoint itself (which is verified on the way).

A run started with `--init-from` is the last stage of a curriculum: its
earlier stages are followed back through the checkpoints' records, and
metadata.json lists every stage (run, samples used, task overrides, config
changes); lineage_metrics.csv holds all stages' rows with `total_samples`
counted from the first, and learning_curve.png draws them with the stage
boundaries. An evaluation.json of the checkpoint replaced is removed: run
`python -m agents.evaluate controllers/NAME` for the new one.

`--standing RUN` instead attaches RUN's checkpoint as the controller's
standing skill (`agents/standing.py`); a walking policy shipped later keeps
it (widened to the walking policy's observation if that has more inputs:
`standing.fit_to_walker`). `--turning RUN DEST` attaches RUN's checkpoint as
the turning skill (`agents/turning.py`). `--heading-hold DIR` writes DIR/heading_hold.json
with the default gains (`agents/heading_hold.py`); shipments keep it.
Each way, evaluate again.
"""
import json
import os
import shutil
import sys

from agents import checkpoint
from agents import heading_hold
from agents import loggers
from agents import plotting
from agents import standing
from agents import training
from agents import turning

STAGE_FIELDS = ("stage", "run", "total_samples")


def _rows_up_to(metrics_path, samples):
  if not os.path.exists(metrics_path):
    return []
  return [r for r in loggers.read_csv(metrics_path) if int(float(r["samples"])) <= samples]


def lineage(checkpoint_path, shipped_stages=(), shipped_sha256=None):
  """The curriculum's stages, first to last: dicts of run, samples used, metadata.

  A stage's samples are those it had when the next stage started from it
  (the next stage's record), or, for the last stage, its checkpoint's. Where
  an earlier stage's run is gone (a fresh checkout has no runs/), the chain
  goes on from `shipped_stages`, the stage list of the controller shipped
  before. A stage started from that shipped controller itself (its record's
  sha256 is `shipped_sha256`) has those stages behind it; a file whose
  sha256 is not the one recorded (overwritten since) counts as gone.
  """
  metadata = checkpoint.read_metadata(checkpoint_path)
  stages = [{"run": os.path.dirname(checkpoint_path), "samples": int(metadata["samples"]),
             "metadata": metadata}]
  record = metadata.get("init_from")

  def from_shipped(end):
    """The first `end` shipped stages, the last cut where `record` left it, then ours."""
    earlier = list(shipped_stages[:end])
    earlier[-1] = dict(earlier[-1], samples=int(record["samples"]))
    return [dict(s, metadata=dict(s)) for s in earlier] + stages[::-1]

  while record:
    path = record["path"]
    run = os.path.dirname(path)
    if shipped_stages and shipped_sha256 is not None and record.get("sha256") == shipped_sha256:
      return from_shipped(len(shipped_stages))
    try:
      parent = checkpoint.read_metadata(path)
      if record.get("sha256") not in (None, checkpoint.file_sha256(path)):
        raise checkpoint.CheckpointError(f"{path}: not the checkpoint the record names")
    except checkpoint.CheckpointError:
      # Gone: the earlier shipment may know this stage (or the one that
      # started from it, shipped before) and those before it.
      known = [s["run"] for s in shipped_stages]
      child = stages[-1]["run"]
      end = (known.index(run) + 1 if run in known
             else known.index(child) if child in known[1:] else None)
      if end is not None:
        return from_shipped(end)
      parent = {}  # gone and unknown: keep what the record says
    stages.append({"run": run, "samples": int(record["samples"]),
                   "metadata": {**record, **{k: parent[k] for k in ("init_from",) if k in parent}}})
    record = parent.get("init_from")
  return stages[::-1]


def _stage_summary(index, stage, first_config):
  m = stage["metadata"]
  config = m.get("config") or {}
  return {"stage": index, "run": stage["run"], "samples": stage["samples"],
          "task_overrides": m.get("task_overrides"), "seed": m.get("seed"),
          "config": config,
          "config_changes": {k: v for k, v in config.items() if first_config.get(k) != v}}


def ship(run_dir, out_dir):
  source = os.path.join(run_dir, "checkpoint.npz")
  metadata = checkpoint.read_metadata(source)  # raises on a bad file, naming it
  os.makedirs(out_dir, exist_ok=True)
  # The lineage first: the run may have started from the controller this
  # shipment replaces.
  lineage_csv = os.path.join(out_dir, "lineage_metrics.csv")
  shipped_stages, shipped_rows, shipped_sha256 = (), [], None
  if os.path.exists(os.path.join(out_dir, "metadata.json")):
    with open(os.path.join(out_dir, "metadata.json")) as f:
      shipped = json.load(f)
    shipped_stages, shipped_sha256 = tuple(shipped.get("stages", ())), shipped.get("sha256")
  if os.path.exists(lineage_csv):
    shipped_rows = loggers.read_csv(lineage_csv)
  stages = lineage(source, shipped_stages, shipped_sha256)
  # A standing skill stays; one that sees less than the new walking policy
  # is widened to its observation (zero weights on the new inputs).
  standing.fit_to_walker(out_dir, metadata)
  target = os.path.join(out_dir, "checkpoint.npz")
  shutil.copyfile(source, target + ".tmp")
  os.replace(target + ".tmp", target)
  # Figures of the replaced checkpoint would now describe the wrong one.
  stale = os.path.join(out_dir, "evaluation.json")
  if os.path.exists(stale):
    os.remove(stale)
  # A run stopped between checkpoints has metric rows past its checkpoint.
  metrics = os.path.join(out_dir, "metrics.csv")
  rows = _rows_up_to(os.path.join(run_dir, "metrics.csv"), metadata["samples"])
  if os.path.exists(metrics):
    os.remove(metrics)
  writer = loggers.CSVLogger(metrics, training.METRIC_FIELDS)
  for row in rows:
    writer.write(row)
  writer.close()

  combined, offset, boundaries = [], 0, []
  for index, stage in enumerate(stages):
    boundaries.append((offset, os.path.basename(stage["run"].rstrip("/")) or stage["run"]))
    own = os.path.join(stage["run"], "metrics.csv")
    if os.path.exists(own):
      rows = _rows_up_to(own, stage["samples"])
    else:  # the run is gone: the rows the earlier shipment kept of it
      rows = [r for r in shipped_rows if r["run"] == stage["run"]
              and int(float(r["samples"])) <= stage["samples"]]
    for row in rows:
      row = {k: v for k, v in row.items() if k not in STAGE_FIELDS}
      combined.append(dict(row, stage=index, run=stage["run"],
                           total_samples=offset + int(float(row["samples"]))))
    offset += stage["samples"]
  if os.path.exists(lineage_csv):
    os.remove(lineage_csv)
  writer = loggers.CSVLogger(lineage_csv, STAGE_FIELDS + training.METRIC_FIELDS)
  for row in combined:
    writer.write(row)
  writer.close()
  plotting.plot_learning_curve(
      lineage_csv, os.path.join(out_dir, "learning_curve.png"),
      title=f"{metadata['task']}: {len(stages)} stage(s)", x="total_samples",
      boundaries=boundaries if len(stages) > 1 else ())

  keep = ("task", "task_overrides", "config", "seed", "samples", "iterations",
          "elapsed_seconds", "code_version", "date", "observation_layout", "blind")
  info = {k: metadata[k] for k in keep if k in metadata}
  info["total_samples"] = offset
  first_config = stages[0]["metadata"].get("config") or stages[0].get("config") or {}
  info["stages"] = [_stage_summary(i, s, first_config) for i, s in enumerate(stages)]
  info["wall_time_hours"] = round(metadata.get("elapsed_seconds", 0.0) / 3600, 3)
  info["sha256"] = checkpoint.file_sha256(target)
  with open(os.path.join(out_dir, "metadata.json"), "w") as f:
    json.dump(info, f, indent=1)
  return info


def attach_standing(run_dir, out_dir):
  manifest = standing.attach(out_dir, run_dir, description=(
      "standing skill: acts from an episode's start while the command is zero"))
  stale = os.path.join(out_dir, "evaluation.json")
  if os.path.exists(stale):
    os.remove(stale)
  return manifest


def attach_turning(run_dir, out_dir):
  manifest = standing.attach(out_dir, run_dir, skill=turning.SKILL, description=(
      "turning skill: acts while the turn command is non-zero"))
  stale = os.path.join(out_dir, "evaluation.json")
  if os.path.exists(stale):
    os.remove(stale)
  return manifest


def attach_heading_hold(out_dir):
  spec = heading_hold.attach(out_dir)
  stale = os.path.join(out_dir, "evaluation.json")
  if os.path.exists(stale):
    os.remove(stale)
  return spec


if __name__ == "__main__":
  if len(sys.argv) == 3 and sys.argv[1] == "--heading-hold":
    print(f"attached the heading hold {attach_heading_hold(sys.argv[2])} to {sys.argv[2]}")
    sys.exit(0)
  if len(sys.argv) == 4 and sys.argv[1] == "--turning":
    manifest = attach_turning(*sys.argv[2:])
    print(f"attached {manifest['source']} ({manifest['samples']} samples) as the turning skill "
          f"of {sys.argv[3]}")
    sys.exit(0)
  if len(sys.argv) == 4 and sys.argv[1] == "--standing":
    manifest = attach_standing(*sys.argv[2:])
    print(f"attached {manifest['source']} ({manifest['samples']} samples) as the standing skill "
          f"of {sys.argv[3]}")
    sys.exit(0)
  if len(sys.argv) != 3:
    sys.exit(__doc__)
  info = ship(*sys.argv[1:])
  print(f"shipped {info['task']}: {info['total_samples']} samples in {len(info['stages'])} "
        f"stage(s); last stage {info['samples']} samples, {info['iterations']} iterations, "
        f"{info['wall_time_hours']} h")
