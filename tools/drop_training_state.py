"""Ships controllers that will train no further as their policy alone.

    python tools/drop_training_state.py controllers/visual_multi ... --results study ...

A shipped checkpoint.npz carried the critic and Adam's moments (4.3 of its
5.2 MB) so that its run could go on. For each CONTROLLER whose run will not,
this replaces it with the policy (actor and observation normaliser): the
final snapshot's bytes where that snapshot holds exactly the checkpoint's
policy (the usual case: git then stores no new blob), else a policy-only
copy. controller.json and metadata.json get the new checksums.

The controller acts exactly as before (the same arrays), so the results
written with it stay its results. In every RESULTS directory's manifest.json
a controller entry with the old checksum takes the new one, and a run entry
records the migration (old and new checksum, and why): the provenance that
a rerun would otherwise have given. The training state stays in git history,
from which a run could still go on.

With --drop-unused-snapshots, the snapshots no RESULTS manifest names go too
(and metadata.json says at which commit history holds them): the final one
is the checkpoint itself now, and the others were never evaluated.
"""
import argparse
import datetime
import json
import os
import sys

from agents.controllers import checkpoint
from agents.controllers import composition
from protocols.storage import history
import ship_controller

REASON = "training state dropped: the same actor and normaliser, shipped policy-only"


def _policy_file(directory):
  """Writes the policy-only checkpoint; returns how ('snapshot' or 'policy'),
  or None where it already is one."""
  path = os.path.join(directory, ship_controller.WALKER_FILE)
  flat, metadata = checkpoint.load(path)
  if not any(k.startswith("params/critic/") for k in flat):
    return None
  snapshot = os.path.join(directory, "snapshots", f"{metadata['samples']}.npz")
  return ship_controller.write_policy(path, path, snapshot if os.path.exists(snapshot) else None)


def _rewrite_records(directory):
  composition.write_spec(directory, composition.read_spec(directory))
  info_path = os.path.join(directory, "metadata.json")
  if os.path.exists(info_path):
    with open(info_path) as f:
      info = json.load(f)
    info["sha256"] = checkpoint.file_sha256(os.path.join(directory, ship_controller.WALKER_FILE))
    info["training_state"] = ship_controller.POLICY_ONLY_NOTE
    with open(info_path + ".tmp", "w") as f:
      json.dump(info, f, indent=1)
    os.replace(info_path + ".tmp", info_path)


def migrate_manifest(path, changes):
  """Gives the entries of `changes` ({old sha256: new sha256}) their new
  checksum in the manifest at `path`, with a run entry saying so; returns the
  names it changed."""
  with open(path) as f:
    manifest = json.load(f)
  moved = {}
  for name, ref in manifest.get("controllers", {}).items():
    if ref.get("sha256") in changes:
      moved[name] = {"from": ref["sha256"], "to": changes[ref["sha256"]]}
      ref["sha256"] = changes[ref["sha256"]]
  if moved:
    manifest.setdefault("runs", []).append({
        "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "argv": ["tools/drop_training_state.py"], "migrated": moved, "reason": REASON})
    with open(path + ".tmp", "w") as f:
      json.dump(manifest, f, indent=1)
      f.write("\n")
    os.replace(path + ".tmp", path)
  return sorted(moved)


def unused_snapshots(directory, manifests):
  """The snapshot files of `directory` that no manifest names as a controller."""
  named = set()
  for path in manifests:
    with open(path) as f:
      named.update(os.path.normpath(ref["source"])
                   for ref in json.load(f).get("controllers", {}).values())
  folder = os.path.join(directory, "snapshots")
  files = sorted(os.listdir(folder)) if os.path.isdir(folder) else []
  return [os.path.join(folder, name) for name in files
          if name.endswith(".npz") and os.path.normpath(os.path.join(folder, name)) not in named]


def drop_snapshots(directory, paths):
  """Removes those of `paths` that HEAD holds as they are (the others stay:
  history would not keep them); metadata.json lists what is left and where
  history keeps the rest. Returns the paths removed."""
  held = {path: history.committed(path) for path in paths}
  gone = [path for path in paths if held[path] is not None]
  for path in gone:
    os.remove(path)
  info_path = os.path.join(directory, "metadata.json")
  with open(info_path) as f:
    info = json.load(f)
  folder = os.path.join(directory, "snapshots")
  left = [name for name in os.listdir(folder) if name.endswith(".npz")] if os.path.isdir(folder) else []
  info["snapshots"] = sorted(int(name[:-4]) for name in left)
  if os.path.isdir(folder) and not os.listdir(folder):
    os.rmdir(folder)
  in_history = info.setdefault("snapshots_in_history", {})
  for path in gone:
    commit = held[path][0]
    in_history[commit] = sorted(set(in_history.get(commit, [])) | {int(os.path.basename(path)[:-4])})
  with open(info_path + ".tmp", "w") as f:
    json.dump(info, f, indent=1)
  os.replace(info_path + ".tmp", info_path)
  return gone


def main(argv=None):
  parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  parser.add_argument("controllers", nargs="+", help="shipped controller directories")
  parser.add_argument("--results", nargs="*", default=[],
                      help="results directories whose manifest.json records them")
  parser.add_argument("--drop-unused-snapshots", action="store_true",
                      help="also remove the snapshots no results manifest names")
  args = parser.parse_args(argv)
  for directory in args.controllers + args.results:
    if not os.path.isdir(directory):
      parser.error(f"{directory}: not a directory")
  changes = {}
  for directory in args.controllers:
    old = composition.checksum(directory)
    how = _policy_file(directory)
    if how is None:
      print(f"{directory}: already its policy alone")
      continue
    _rewrite_records(directory)
    changes[old] = composition.checksum(directory)
    print(f"{directory}: policy only ({how}), sha256 {old[:12]} -> {changes[old][:12]}")
  for path in (os.path.join(d, "manifest.json") for d in args.results):
    if not os.path.exists(path):
      print(f"{path}: none; nothing to migrate")
      continue
    names = migrate_manifest(path, changes)
    print(f"{path}: {len(names)} controller(s) take their new checksum {names}")
  if args.drop_unused_snapshots:
    manifests = [p for p in (os.path.join(d, "manifest.json") for d in args.results)
                 if os.path.exists(p)]
    for directory in args.controllers:
      paths = unused_snapshots(directory, manifests)
      gone = drop_snapshots(directory, paths)
      kept = sorted(set(paths) - set(gone))
      print(f"{directory}: {len(gone)} snapshot(s) removed, kept in git history"
            + (f"; not committed as they are, so kept here: {kept}" if kept else ""))
  return 0


if __name__ == "__main__":
  sys.exit(main())
