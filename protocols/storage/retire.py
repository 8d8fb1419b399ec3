"""`python -m protocols.retire NAME [NAME ...] --out study/`: set a controller's results aside.

A results directory refuses a controller whose checksum changed (a
reshipped network): its rows would no longer mean one thing. Retiring takes
every row of the named controllers out of trials.csv and footfalls.csv and
moves the controller's manifest entry to the manifest's `retired` list; the
reshipped controller can then run into the same directory.

Nothing is lost, and nothing is copied that git already holds. Where the
tables holding the rows are committed unmodified, the entry records that
commit and the files' paths in it (`commit`, `rows`), and `--extract`
reads the rows back from history. Otherwise the rows go to an archive,
`retired/<name>-<sha12>/` (trials.csv, footfalls.csv.gz, controller.json).

Crash-safe in this order: the retired entry (and any archive, merged with
one already there) is written first, then the live tables without those
rows, then the manifest without the controller; a rerun after a crash
finds the entry and finishes. It holds the directory as a protocol run does
(tables.exclusive): it refuses to start while a run writes there.
"""
import argparse
import csv
import datetime
import gzip
import io
import json
import os
import shutil
import sys

from protocols.storage import history
from protocols.trials import manifest as manifest_lib
from protocols.trials import tables

RETIRED = "retired"
FOOTFALL_KEY = tables.KEY_COLUMNS + ("footfall_index",)
ARCHIVE_FILES = {"trials": "trials.csv", "footfalls": "footfalls.csv.gz"}


def label(entry):
  """NAME-SHA12: a retired controller told apart from another of its name."""
  return f"{tables.safe_name(entry['name'])}-{entry['sha256'][:12]}"


def archive_directory(out, name, sha256):
  return os.path.join(out, RETIRED, label({"name": name, "sha256": sha256}))


def _read(path, opener=open):
  if not os.path.exists(path):
    return []
  with opener(path, "rt", newline="") as f:
    return list(csv.DictReader(f))


def _write(path, columns, rows, opener=open):
  temporary = path + ".tmp"
  with opener(temporary, "wt", newline="") as f:
    writer = csv.writer(f, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
      writer.writerow([row[c] for c in columns])
  with open(temporary, "rb") as f:
    os.fsync(f.fileno())
  os.replace(temporary, path)


def _union(old, new, key):
  seen, rows = set(), []
  for row in old + new:
    k = tuple(row[c] for c in key)
    if k not in seen:
      seen.add(k)
      rows.append(row)
  return rows


def retire(out, name):
  """Takes controller `name`'s rows out of results directory `out`.

  Returns (where the rows are kept, in words; trials retired; footfalls retired).
  Raises:
    ValueError: if `out` has no manifest, or neither it nor the tables know `name`.
  """
  manifest_path = os.path.join(out, "manifest.json")
  if not os.path.exists(manifest_path):
    raise ValueError(f"{out} has no manifest.json: not a results directory")
  with tables.exclusive(out):
    return _retire_holding(out, name, manifest_path)


def _in_history(out, name, trials, footfalls):
  """{'commit', 'rows'} when git's HEAD holds the controller's rows as the tables
  do now, else None. Each table may be committed whole or as the controller's
  packed part (protocols.pack); either must hold exactly the live rows."""
  held_trials = _held(out, name, trials, tables.PACKED_TRIALS)
  if held_trials is None:
    return None
  held_footfalls = _held(out, name, footfalls, tables.PACKED_FOOTFALLS) if footfalls else None
  if footfalls and (held_footfalls is None or held_footfalls[0] != held_trials[0]):
    return None
  return {"commit": held_trials[0], "rows": {
      "trials": held_trials[1], "footfalls": held_footfalls[1] if held_footfalls else None}}


def _held(out, name, live, table):
  """(commit, path) of the committed file holding exactly `live`, the
  controller's rows of `table`: its packed part, or the whole table."""
  for path, opener in ((tables.packed_part(out, name, table), gzip.open),
                       (os.path.join(out, f"{table}.csv"), open)):
    held = history.committed(path) if os.path.exists(path) else None
    if held and [r for r in _read(path, opener) if r["controller"] == name] == live:
      return held
  return None


def _retire_holding(out, name, manifest_path):
  manifest = manifest_lib.read(manifest_path)
  results = tables.Results(out)
  results.open()  # repairs a torn last line before the files are rewritten
  trials = [r for r in results.trials.rows() if r["controller"] == name]
  footfalls = [r for r in results.footfalls.rows() if r["controller"] == name]
  ref = manifest["controllers"].get(name)
  if ref is None:
    if trials or footfalls:
      raise ValueError(f"{out}: rows of {name!r} but no manifest entry for it: "
                       "the directory is inconsistent; retire it by hand")
    known = ", ".join(sorted(manifest["controllers"])) or "none"
    raise ValueError(f"{out} has no results of controller {name!r} (it has: {known})")

  retired = manifest.setdefault(RETIRED, [])
  # An entry still marked pending is a retirement a crash cut: finish it.
  pending = [e for e in retired if e.get("pending") and e["name"] == name]
  entry = pending[-1] if pending else None
  if entry is None:
    entry = dict(ref, retired=datetime.datetime.now(datetime.timezone.utc).isoformat(
        timespec="seconds"), trials=len(trials), footfalls=len(footfalls), pending=True)
    entry.update(_in_history(out, name, trials, footfalls) or
                 {"archive": os.path.relpath(archive_directory(out, name, ref["sha256"]), out)})
    retired.append(entry)
  if "archive" in entry:
    entry["trials"], entry["footfalls"] = _archive(out, entry, ref, trials, footfalls)
  manifest_lib.write(manifest_path, manifest)

  results.trials.keep_only(lambda row: row["controller"] != name)
  results.footfalls.keep_only(lambda row: row["controller"] != name)
  del manifest["controllers"][name]
  del entry["pending"]
  manifest_lib.write(manifest_path, manifest)
  where = (os.path.join(out, entry["archive"]) if "archive" in entry
           else f"git history (commit {entry['commit'][:12]})")
  return where, len(trials), len(footfalls)


def _archive(out, entry, ref, trials, footfalls):
  """Writes (merges) the archive of a retirement; returns its (trials, footfalls)."""
  archive = os.path.join(out, entry["archive"])
  os.makedirs(archive, exist_ok=True)
  trials_path = os.path.join(archive, ARCHIVE_FILES["trials"])
  footfalls_path = os.path.join(archive, ARCHIVE_FILES["footfalls"])
  trials = _union(_read(trials_path), trials, tables.KEY_COLUMNS)
  footfalls = _union(_read(footfalls_path, gzip.open), footfalls, FOOTFALL_KEY)
  _write(trials_path, tables.TRIAL_COLUMNS, trials)
  _write(footfalls_path, tables.FOOTFALL_COLUMNS, footfalls, gzip.open)
  with open(os.path.join(archive, "controller.json"), "w") as f:
    json.dump(ref, f, indent=1)
    f.write("\n")
  return len(trials), len(footfalls)


def find(out, which):
  """The retired entry of `which` in `out`: a name, or NAME-SHA12 where a name
  was retired more than once."""
  manifest = manifest_lib.read(os.path.join(out, "manifest.json"))
  if manifest is None:
    raise ValueError(f"{out} has no manifest.json: not a results directory")
  retired = manifest.get(RETIRED, [])
  found = [e for e in retired if which in (e["name"], label(e))]
  if len(found) != 1:
    known = ", ".join(label(e) for e in retired) or "none"
    raise ValueError(f"{out}: {which!r} names {len(found)} retired controllers "
                     f"(retired: {known})")
  return found[0]


def retired_rows(out, entry):
  """(trial rows, footfall rows) of a retired entry, from its archive or from git."""
  tables_read = {}
  for kind in ("trials", "footfalls"):
    if "archive" in entry:
      path = os.path.join(out, entry["archive"], ARCHIVE_FILES[kind])
      tables_read[kind] = _read(path, gzip.open if path.endswith(".gz") else open)
    elif entry["rows"][kind] is None:
      tables_read[kind] = []
    else:
      text = history.read(out, entry["commit"], entry["rows"][kind])
      tables_read[kind] = [r for r in csv.DictReader(io.StringIO(text, newline=""))
                           if r["controller"] == entry["name"]]
  got = (len(tables_read["trials"]), len(tables_read["footfalls"]))
  expected = (entry["trials"], entry.get("footfalls", got[1]))
  if got != expected:
    raise ValueError(f"{out}: retired {entry['name']} should have {expected[0]} trials and "
                     f"{expected[1]} footfalls; its source gives {got[0]} and {got[1]}")
  return tables_read["trials"], tables_read["footfalls"]


def extract(out, which, to):
  """Writes a retired controller's rows to directory `to` in the archive's form
  (trials.csv, footfalls.csv.gz, controller.json), e.g. for tools/paired_trials.py.
  Refuses a `to` that exists and is not empty: nothing is overwritten."""
  entry = find(out, which)
  if os.path.exists(to) and os.listdir(to):
    raise ValueError(f"{to} exists and is not empty: extract into a new directory")
  trials, footfalls = retired_rows(out, entry)
  os.makedirs(to, exist_ok=True)
  _write(os.path.join(to, ARCHIVE_FILES["trials"]), tables.TRIAL_COLUMNS, trials)
  _write(os.path.join(to, ARCHIVE_FILES["footfalls"]), tables.FOOTFALL_COLUMNS, footfalls,
         gzip.open)
  ref = {k: entry[k] for k in ("name", "source", "sha256") if k in entry}
  with open(os.path.join(to, "controller.json"), "w") as f:
    json.dump(ref, f, indent=1)
    f.write("\n")
  return entry, len(trials), len(footfalls)


def drop_archives(out):
  """Replaces each archive that HEAD holds unmodified by its commit and paths,
  and removes it from the tree; an archive not committed as it is stays.
  Returns the entries changed."""
  manifest_path = os.path.join(out, "manifest.json")
  with tables.exclusive(out):
    manifest = manifest_lib.read(manifest_path)
    if manifest is None:
      raise ValueError(f"{out} has no manifest.json: not a results directory")
    changed = []
    for entry in manifest.get(RETIRED, []):
      if "archive" not in entry:
        continue
      archive = os.path.join(out, entry["archive"])
      held = {kind: history.committed(os.path.join(archive, file_name))
              for kind, file_name in ARCHIVE_FILES.items()}
      if None in held.values() or len({h[0] for h in held.values()}) != 1:
        continue
      trials, footfalls = retired_rows(out, entry)
      entry["footfalls"] = len(footfalls)
      entry["commit"] = held["trials"][0]
      entry["rows"] = {kind: h[1] for kind, h in held.items()}
      del entry["archive"]
      if retired_rows(out, entry) != (trials, footfalls):
        raise ValueError(f"{archive}: git's copy differs from the archive; left as it is")
      changed.append((entry, archive))
    manifest_lib.write(manifest_path, manifest)
    for _, archive in changed:
      shutil.rmtree(archive)
    if os.path.isdir(os.path.join(out, RETIRED)) and not os.listdir(os.path.join(out, RETIRED)):
      os.rmdir(os.path.join(out, RETIRED))
  return [entry for entry, _ in changed]


def main(argv=None):
  parser = argparse.ArgumentParser(prog="python -m protocols.retire",
                                   description=__doc__.split("\n")[0])
  parser.add_argument("names", nargs="*", help="controller names, as in trials.csv")
  parser.add_argument("--out", required=True, help="the results directory")
  parser.add_argument("--extract", metavar="NAME", help="write a retired controller's rows "
                      "(NAME, or NAME-SHA12) to --to, from its archive or git history")
  parser.add_argument("--to", help="the new directory --extract writes")
  parser.add_argument("--drop-archives", action="store_true",
                      help="replace committed retired/ archives by their commit "
                      "(history keeps them)")
  args = parser.parse_args(argv)
  actions = bool(args.names) + bool(args.extract) + args.drop_archives
  if actions != 1 or bool(args.to) != bool(args.extract):
    parser.error("give controller names, or --extract NAME --to DIR, or --drop-archives")
  try:
    if args.extract:
      entry, trials, footfalls = extract(args.out, args.extract, args.to)
      print(f"{entry['name']} ({entry['sha256'][:12]}): {trials} trials and {footfalls} "
            f"footfalls written to {args.to}")
    elif args.drop_archives:
      for entry in drop_archives(args.out):
        print(f"{entry['name']} ({entry['sha256'][:12]}): archive removed; its rows are at "
              f"commit {entry['commit'][:12]}, {entry['rows']['trials']}")
    for name in args.names:
      where, trials, footfalls = retire(args.out, name)
      print(f"{name}: {trials} trials and {footfalls} footfalls retired; kept in {where}")
  except ValueError as error:
    parser.exit(2, f"protocols.retire: {error}\n")
  except OSError as error:
    parser.exit(2, f"protocols.retire: {error.strerror or error}: {error.filename or args.out}\n")
  return 0


if __name__ == "__main__":
  sys.exit(main())
