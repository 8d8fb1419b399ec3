"""Copies a training run into controllers/NAME as a shipped controller.

  python tools/ship_controller.py runs/blind controllers/blind
  python tools/ship_controller.py runs/visual_multi controllers/visual_multi
  python tools/ship_controller.py --policy-only runs/visual_multi controllers/visual_multi
  python tools/ship_controller.py --policy-only --snapshots 4 runs/visual_multi controllers/visual_multi
  python tools/ship_controller.py --standing runs/blind controllers/blind
  python tools/ship_controller.py --turning runs/stage28 controllers/blind
  python tools/ship_controller.py --heading-hold controllers/blind

Writes checkpoint.npz (the run's latest), metrics.csv (the run's own rows up
to that checkpoint), metadata.json (task, task overrides, config, seed,
samples, iterations, wall time, code version and date, read from the
checkpoint itself, which is verified on the way) and controller.json
(`agents.controllers.composition`): a new controller is one network, or a residual on
the base its run recorded (named by its path relative to DIR); a controller
shipped before keeps its composition with the new network in its place.

A run started with `--init-from` is the last stage of a curriculum: its
earlier stages are followed back through the checkpoints' records, and
metadata.json lists every stage (run, samples used, task overrides, config
changes); lineage_metrics.csv holds all stages' rows with `total_samples`
counted from the first, and learning_curve.png draws them with the stage
boundaries. An evaluation.json of the checkpoint replaced is removed: run
`python -m agents.evaluate controllers/NAME` for the new one.

`--policy-only` ships the actor and the observation normaliser alone (about
a sixth of a visual checkpoint: the critic and Adam's moments stay in RUN),
for a controller whose training will not go on from the shipment; its
metadata says so, and `agents.train --resume` refuses it by name. Where the
final snapshot is shipped too, the checkpoint is that snapshot's bytes, so a
reship adds one blob for both. By default only the final snapshot ships, and
only where the run took one at its last sample; `--snapshots N` ships N,
evenly spread, the last included (for `protocols.trajectory`), and 0 none.

`--standing RUN DIR` instead puts RUN's checkpoint beside DIR's walker as
its standing skill (a stand_walk part, `agents/controllers/standing.py`); a walking
network shipped later keeps it (widened to the walker's observation if that
has more inputs: `agents.controllers.new_inputs`). `--turning RUN DIR` puts RUN's
checkpoint beside the straight walker as the turning skill (a turn_walk
part, `agents/controllers/turning.py`). `--heading-hold DIR` wraps DIR's controller in
the heading hold with the default gains (`agents/controllers/heading_hold.py`);
shipments keep it. Each way, evaluate again.
"""
import dataclasses
import json
import os
import shutil
import sys

import numpy as np

from agents.controllers import checkpoint
from agents.controllers import composition
from agents.controllers import controller as controller_lib
from agents.controllers import heading_hold
from agents.training import loggers
from agents.controllers import new_inputs
from agents.ppo import config as config_lib
from agents.training import plotting
from agents.training import trainer

WALKER_FILE = "checkpoint.npz"
POLICY_PREFIXES = ("params/actor/", "normalizer/")
# metadata['training_state'] of a policy-only shipment (agents.training.trainer reads it).
POLICY_ONLY_NOTE = "dropped when shipped: resume from the run that trained it"
# Snapshots copied beside a shipped controller by default (None): the final
# one, which a policy-only checkpoint shares its blob with, so it costs
# nothing, and none where the run took no snapshot at its last sample (its
# last would be an earlier policy no result names). Each snapshot more is a
# policy's 0.88 MB in history for good (`--snapshots N` for a developmental
# trajectory); the run keeps them all.
SNAPSHOTS_KEPT = None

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


# A field added to PPOConfig after a stage ran was at its default there.
_DEFAULTS = config_lib.PPOConfig().to_dict()


def _stage_summary(index, stage, first_config):
  m = stage["metadata"]
  config = m.get("config") or {}
  return {"stage": index, "run": stage["run"], "samples": stage["samples"],
          "task_overrides": m.get("task_overrides"), "seed": m.get("seed"),
          "config": config,
          "config_changes": {k: v for k, v in config.items()
                             if first_config.get(k, _DEFAULTS.get(k)) != v}}


def policy_arrays(flat):
  """The arrays a controller acts with: the actor and the observation
  normaliser (not the critic, not Adam's moments)."""
  return {k: v for k, v in flat.items() if k.startswith(POLICY_PREFIXES)}


def write_policy(source, target, snapshot=None):
  """Writes the actor and normaliser of the checkpoint `source` to `target`
  (which may be `source` itself): as the bytes of `snapshot` where that
  shipped snapshot holds exactly them, so that git stores no second blob,
  else as a policy-only checkpoint. Returns how ('snapshot' or 'policy')."""
  flat, metadata = checkpoint.load(source)
  policy = policy_arrays(flat)
  if snapshot is not None and _holds(snapshot, policy):
    shutil.copyfile(snapshot, target + ".tmp")
    os.replace(target + ".tmp", target)
    how = "snapshot"
  else:
    checkpoint.save(target, policy, dict(metadata, training_state=POLICY_ONLY_NOTE))
    how = "policy"
  written, _ = checkpoint.load(target)
  if written.keys() != policy.keys() or not all(np.array_equal(written[k], policy[k])
                                                for k in policy):
    raise RuntimeError(f"{target}: the policy-only file does not hold {source}'s policy")
  return how


def _write_walker(source, target, policy_only, final_snapshot):
  """The run's checkpoint as DIR's network: whole, or its policy alone."""
  if not policy_only:
    shutil.copyfile(source, target + ".tmp")
    os.replace(target + ".tmp", target)
    return
  write_policy(source, target, final_snapshot if os.path.exists(final_snapshot) else None)


def ship(run_dir, out_dir, policy_only=False, snapshots_kept=SNAPSHOTS_KEPT):
  """Ships RUN as DIR (see the module docstring); `policy_only` drops the
  critic and Adam's state from the shipped checkpoint; `snapshots_kept` of
  the run's snapshots go beside it, evenly spread, the last included (None:
  the final one alone, where the run has it)."""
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
  target = os.path.join(out_dir, WALKER_FILE)
  # Snapshots first: a policy-only walker is the final one's bytes.
  snapshots = _ship_snapshots(run_dir, out_dir, metadata["samples"], snapshots_kept)
  final_snapshot = os.path.join(out_dir, trainer.SNAPSHOT_DIR, f"{metadata['samples']}.npz")
  _write_walker(source, target, policy_only, final_snapshot)
  _write_composition(out_dir, metadata)
  _remove_stale_evaluation(out_dir)
  # A run stopped between checkpoints has metric rows past its checkpoint.
  metrics = os.path.join(out_dir, "metrics.csv")
  rows = _rows_up_to(os.path.join(run_dir, "metrics.csv"), metadata["samples"])
  if os.path.exists(metrics):
    os.remove(metrics)
  writer = loggers.CSVLogger(metrics, trainer.METRIC_FIELDS)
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
  writer = loggers.CSVLogger(lineage_csv, STAGE_FIELDS + trainer.METRIC_FIELDS)
  for row in combined:
    writer.write(row)
  writer.close()
  plotting.plot_learning_curve(
      lineage_csv, os.path.join(out_dir, "learning_curve.png"),
      title=f"{metadata['task']}: {len(stages)} stage(s)", x="total_samples",
      boundaries=boundaries if len(stages) > 1 else ())

  keep = ("task", "task_overrides", "config", "seed", "samples", "iterations",
          "elapsed_seconds", "code_version", "date", "observation_layout", "blind",
          "command_offset")
  info = {k: metadata[k] for k in keep if k in metadata}
  info["total_samples"] = offset
  first_config = stages[0]["metadata"].get("config") or stages[0].get("config") or {}
  info["stages"] = [_stage_summary(i, s, first_config) for i, s in enumerate(stages)]
  info["wall_time_hours"] = round(metadata.get("elapsed_seconds", 0.0) / 3600, 3)
  budget = study_budget(metadata["task"])
  if budget:
    info["study_samples"] = budget
    info["fraction_of_study"] = offset / budget
  episodes = os.path.join(run_dir, trainer.EPISODES_NAME)
  if os.path.exists(episodes):
    kept = os.path.join(out_dir, trainer.EPISODES_NAME)
    with open(episodes) as f, open(kept + ".tmp", "w") as g:
      g.writelines(line for line in f if _iteration_of(line) <= metadata["iterations"])
    os.replace(kept + ".tmp", kept)
    plotting.plot_success_curve(kept, os.path.join(out_dir, trainer.SUCCESS_CURVE_NAME),
                                title=f"{metadata['task']}: training episodes crossed")
  info["snapshots"] = snapshots
  info["sha256"] = checkpoint.file_sha256(target)
  with open(os.path.join(out_dir, "metadata.json"), "w") as f:
    json.dump(info, f, indent=1)
  return info


def study_budget(task):
  """The study's training samples for a visual task (its Table I iterations x
  the framework's 50,000 samples per iteration), or None."""
  from cassie_suite import regimens  # pylint: disable=import-outside-toplevel
  name = regimens.VISUAL_TASKS.get(task)
  return None if name is None else regimens.REGIMENS[name].iterations * 50_000


def _iteration_of(line):
  try:
    return int(json.loads(line)["iteration"])
  except (ValueError, KeyError, TypeError):
    return 10 ** 12  # a torn line: dropped


def _ship_snapshots(run_dir, out_dir, samples, keep=SNAPSHOTS_KEPT):
  """Copies up to `keep` of the run's snapshots (evenly spread, the last
  included), actor and normaliser only, into DIR/snapshots/; their sample
  counts. `keep` None: the snapshot at `samples` alone, where there is one."""
  source = os.path.join(run_dir, trainer.SNAPSHOT_DIR)
  if not os.path.isdir(source):
    return []
  counts = sorted(int(name[:-4]) for name in os.listdir(source)
                  if name.endswith(".npz") and name[:-4].isdigit() and int(name[:-4]) <= samples)
  if keep is None:
    counts = [c for c in counts if c == samples]
  elif keep <= 1:
    counts = counts[-keep:] if keep else []
  elif len(counts) > keep:
    step = (len(counts) - 1) / (keep - 1)
    counts = sorted({counts[round(i * step)] for i in range(keep)})
  target = os.path.join(out_dir, trainer.SNAPSHOT_DIR)
  if counts:
    os.makedirs(target, exist_ok=True)
  for count in counts:
    flat, metadata = checkpoint.load(os.path.join(source, f"{count}.npz"))
    actor = policy_arrays(flat)
    path = os.path.join(target, f"{count}.npz")
    if not _holds(path, actor):  # a copy shipped before keeps its bytes (no churn)
      checkpoint.save(path, actor, metadata)
  return counts


def _holds(path, arrays):
  """Whether the checkpoint at `path` exists with exactly these arrays."""
  if not os.path.exists(path):
    return False
  existing, _ = checkpoint.load(path)
  return existing.keys() == arrays.keys() and all(
      np.array_equal(existing[k], arrays[k]) for k in arrays)


def _remove_stale_evaluation(out_dir):
  """Figures of a replaced part would now describe the wrong controller."""
  stale = os.path.join(out_dir, "evaluation.json")
  if os.path.exists(stale):
    os.remove(stale)


def _walker_node(node):
  """The node of the walking network (WALKER_FILE) in a composition."""
  for part in composition.iter_nodes(node):
    if part.get("file") == WALKER_FILE:
      return part
  raise ValueError(f"the composition names no {WALKER_FILE}")


def _write_composition(out_dir, metadata):
  """controller.json for a newly shipped walker: the composition shipped
  before with the new network in it (a standing skill widened to its
  observation), or one network, or a residual on the run's base."""
  if os.path.isfile(composition.spec_path(out_dir)):
    spec = composition.read_spec(out_dir)
    for part in composition.iter_nodes(spec["root"]):
      if part["kind"] == "stand_walk" and part["walk"].get("file") == WALKER_FILE:
        _fit_to_walker(os.path.join(out_dir, part["stand"]["file"]), metadata)
    composition.write_spec(out_dir, spec)
    return
  if "blind" in metadata:
    base = os.path.relpath(os.path.abspath(metadata["blind"]["path"]), os.path.abspath(out_dir))
    root = {"kind": "residual", "file": WALKER_FILE, "base": {"controller": base}}
  else:
    root = {"kind": "network", "file": WALKER_FILE}
  description = f"trained on {metadata['task']}"
  offset = metadata.get("command_offset")
  if offset:
    reach = (f"up to {offset['limit']:g}" if offset.get("down_limit") is None else
             f"-{offset['down_limit']:g} to +{offset['limit']:g}")
    description += (f", its residual also offsetting the base's {offset['observation']}"
                    f"[{offset['index']}] by {reach} (gain "
                    f"{offset.get('gain', 1.0):g}): beyond the study's actions")
  composition.write_spec(out_dir, {"name": os.path.basename(os.path.normpath(out_dir)),
                                   "description": description, "root": root})


def _fit_to_walker(path, walker_metadata):
  """Widens the standing network at `path` to the walker's observation
  (zero weights on the new inputs: it stands exactly as before)."""
  layout = walker_metadata.get("observation_layout")
  if checkpoint.read_metadata(path).get("observation_layout") == layout:
    return []
  added = new_inputs.widen_checkpoint(path, path + ".widened", layout,
                                      controller_lib.task_options_of(walker_metadata))
  os.replace(path + ".widened", path)
  return added


def _copy_skill(run_dir, out_dir, skill):
  source = controller_lib.resolve_checkpoint_path(run_dir)
  metadata = checkpoint.read_metadata(source)  # a bad file fails here, named
  relative = os.path.join(skill, WALKER_FILE)
  target = os.path.join(out_dir, relative)
  os.makedirs(os.path.dirname(target), exist_ok=True)
  shutil.copyfile(source, target + ".tmp")
  os.replace(target + ".tmp", target)
  return {"kind": "network", "file": relative, "source": os.path.dirname(source),
          "samples": int(metadata.get("samples", 0))}


def _wrap(out_dir, find, wrap):
  """Replaces the node `find(root)` picks with `wrap(node)`; writes the spec."""
  spec = composition.read_spec(out_dir)
  target = find(spec["root"])
  wrapped = wrap(dict(target))
  target.clear()
  target.update(wrapped)
  _remove_stale_evaluation(out_dir)
  return composition.write_spec(out_dir, spec)


def attach_standing(run_dir, out_dir):
  stand = dict(_copy_skill(run_dir, out_dir, "standing"), description=(
      "standing skill: acts from an episode's start while the command is zero"))
  return _wrap(out_dir, _walker_node,
               lambda walk: {"kind": "stand_walk", "walk": walk, "stand": stand})


def attach_turning(run_dir, out_dir):
  turn = dict(_copy_skill(run_dir, out_dir, "turning"), description=(
      "turning skill: acts while the turn command is non-zero"))

  def straight(root):  # under a heading hold, if there is one
    return root["inner"] if root["kind"] == "heading_hold" else root
  return _wrap(out_dir, straight,
               lambda node: {"kind": "turn_walk", "straight": node, "turning": turn})


def attach_heading_hold(out_dir):
  gains = dataclasses.asdict(heading_hold.Gains())
  return _wrap(out_dir, lambda root: root,
               lambda node: {"kind": "heading_hold", "inner": node, "gains": gains})


if __name__ == "__main__":
  if len(sys.argv) == 3 and sys.argv[1] == "--heading-hold":
    spec = attach_heading_hold(sys.argv[2])
    print(f"{sys.argv[2]}: {composition.describe_spec(spec['root'])}")
    sys.exit(0)
  if len(sys.argv) == 4 and sys.argv[1] in ("--turning", "--standing"):
    attach = attach_turning if sys.argv[1] == "--turning" else attach_standing
    spec = attach(*sys.argv[2:])
    print(f"{sys.argv[3]}: {composition.describe_spec(spec['root'])}")
    sys.exit(0)
  policy_only = "--policy-only" in sys.argv[1:]
  arguments = [a for a in sys.argv[1:] if a != "--policy-only"]
  kept = SNAPSHOTS_KEPT
  if "--snapshots" in arguments:
    at = arguments.index("--snapshots")
    value = arguments[at + 1] if at + 1 < len(arguments) else ""
    if not value.isdigit():
      print(f"--snapshots takes a count of snapshots (0 or more), not {value!r}",
            file=sys.stderr)
      sys.exit(2)
    kept, arguments = int(value), arguments[:at] + arguments[at + 2:]
  if len(arguments) != 2:
    sys.exit(__doc__)
  info = ship(*arguments, policy_only=policy_only, snapshots_kept=kept)
  print(f"shipped {info['task']}: {info['total_samples']} samples in {len(info['stages'])} "
        f"stage(s); last stage {info['samples']} samples, {info['iterations']} iterations, "
        f"{info['wall_time_hours']} h")
