"""`python -m protocols.retire NAME [NAME ...] --out study/`: set a controller's results aside.

A results directory refuses a controller whose checksum changed (a
reshipped network): its rows would no longer mean one thing. Retiring moves
every row of the named controllers out of trials.csv and footfalls.csv into
`retired/<name>-<sha12>/` (trials.csv, footfalls.csv.gz, controller.json)
and drops them from the manifest's controllers, recording the retirement in
its `retired` list; the reshipped controller can then run into the same
directory. Nothing is deleted: the archive holds every retired row.

Crash-safe in this order: the archive is written first (merged with any
archive already there, so a rerun after a crash loses nothing), then the
live tables are rewritten without those rows, then the manifest. It holds
the directory as a protocol run does (tables.exclusive): it refuses to
start while a run writes there.
"""
import argparse
import csv
import datetime
import gzip
import json
import os
import sys

from protocols.trials import manifest as manifest_lib
from protocols.trials import tables

RETIRED = "retired"
FOOTFALL_KEY = tables.KEY_COLUMNS + ("footfall_index",)


def safe_name(name):
  """A controller's name as one path component."""
  return name.replace(":", "_").replace("/", "_")


def archive_directory(out, name, sha256):
  return os.path.join(out, RETIRED, f"{safe_name(name)}-{sha256[:12]}")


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
  """Moves controller `name`'s rows in results directory `out` to its archive.

  Returns (archive directory, trials moved, footfalls moved).
  Raises:
    ValueError: if `out` has no manifest, or neither it nor the tables know `name`.
  """
  manifest_path = os.path.join(out, "manifest.json")
  if not os.path.exists(manifest_path):
    raise ValueError(f"{out} has no manifest.json: not a results directory")
  with tables.exclusive(out):
    return _retire_holding(out, name, manifest_path)


def _retire_holding(out, name, manifest_path):
  with open(manifest_path) as f:
    manifest = json.load(f)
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

  archive = archive_directory(out, name, ref["sha256"])
  os.makedirs(archive, exist_ok=True)
  trials_path = os.path.join(archive, "trials.csv")
  footfalls_path = os.path.join(archive, "footfalls.csv.gz")
  _write(trials_path, tables.TRIAL_COLUMNS,
         _union(_read(trials_path), trials, tables.KEY_COLUMNS))
  _write(footfalls_path, tables.FOOTFALL_COLUMNS,
         _union(_read(footfalls_path, gzip.open), footfalls, FOOTFALL_KEY), gzip.open)
  with open(os.path.join(archive, "controller.json"), "w") as f:
    json.dump(ref, f, indent=1)
    f.write("\n")

  results.trials.keep_only(lambda row: row["controller"] != name)
  results.footfalls.keep_only(lambda row: row["controller"] != name)

  manifest = json.loads(json.dumps(manifest))
  del manifest["controllers"][name]
  manifest.setdefault(RETIRED, []).append(dict(
      ref, retired=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
      archive=os.path.relpath(archive, out), trials=len(_read(trials_path))))
  manifest_lib.write(manifest_path, manifest)
  return archive, len(trials), len(footfalls)


def main(argv=None):
  parser = argparse.ArgumentParser(prog="python -m protocols.retire",
                                   description=__doc__.split("\n")[0])
  parser.add_argument("names", nargs="+", help="controller names, as in trials.csv")
  parser.add_argument("--out", required=True, help="the results directory")
  args = parser.parse_args(argv)
  for name in args.names:
    try:
      archive, trials, footfalls = retire(args.out, name)
    except ValueError as error:
      parser.exit(2, f"protocols.retire: {error}\n")
    print(f"{name}: {trials} trials and {footfalls} footfalls moved to {archive}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
