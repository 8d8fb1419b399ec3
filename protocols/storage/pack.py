"""`python -m protocols.pack DIR` / `--unpack DIR`: both tables as one file per controller.

A committed table changes whole in git whenever any one controller's rows
are rerun, and git's deltas then cost about twice the new rows (the old
base is stored again as a delta against the new one). Packing writes
`DIR/footfalls/<controller>.csv.gz` and `DIR/trials/<controller>.csv.gz`,
one per controller, each byte-for-byte reproducible (gzip with no name and
no time), so a rerun of one controller changes two small files and the
others keep their bytes. footfalls.csv and trials.csv stay what a run writes
and a reader reads: unpacking rebuilds them from the parts, and
`trials_table` rebuilds trials.csv on its own wherever a reader needs it.

Pack holds the directory as a protocol run does (tables.exclusive). Unpack
never overwrites rows: an existing table is left alone when it holds the
parts' rows already, and refused when it holds anything else. It checks
the parts against each other, as pack checks the tables: a damaged part, a
missing one, or any trial whose footfalls are not its footfall_count is
refused, and nothing is written.
"""
import argparse
import csv
import gzip
import io
import json
import os
import sys
import tempfile
import zlib

from protocols.trials import tables

PARTS = tables.PACKED_FOOTFALLS
SUFFIX = tables.PACKED_SUFFIX
# (file, columns, parts folder) of each packed table; trials first, as the
# footfalls are checked against the trials.
TRIALS = ("trials.csv", tables.TRIAL_COLUMNS, tables.PACKED_TRIALS)
FOOTFALLS = ("footfalls.csv", tables.FOOTFALL_COLUMNS, tables.PACKED_FOOTFALLS)


def part_name(controller):
  """The file name of a controller's part (its name, made safe for a path)."""
  return os.path.basename(tables.packed_part("", controller))


def _lines(rows):
  buffer = io.StringIO()
  writer = csv.writer(buffer, lineterminator="\n")
  for row in rows:
    writer.writerow(row)
  return buffer.getvalue()


def _read_raw(path, table=FOOTFALLS, opener=open):
  """The rows (lists of strings) of a table, its header checked."""
  with opener(path, "rt", newline="") as f:
    reader = csv.reader(f)
    header = tuple(next(reader, ()))
    if header != table[1]:
      raise ValueError(f"{path}: header is not {table[0]}'s ({', '.join(table[1])})")
    return list(reader)


def _write_part(path, rows, table):
  """Writes one part atomically; the same rows always give the same bytes."""
  data = _lines([table[1]] + rows).encode()
  temporary = path + ".tmp"
  with open(temporary, "wb") as raw:
    with gzip.GzipFile(filename="", mode="wb", fileobj=raw, compresslevel=9, mtime=0) as f:
      f.write(data)
    raw.flush()
    os.fsync(raw.fileno())
  os.replace(temporary, path)


def _by_controller(directory, table):
  """{controller: rows} of DIR's table; a torn line is refused."""
  source = os.path.join(directory, table[0])
  column = table[1].index("controller")
  by_controller = {}
  for number, row in enumerate(_read_raw(source, table), start=2):
    if len(row) != len(table[1]):
      raise ValueError(f"{source}: line {number} has {len(row)} fields, expected "
                       f"{len(table[1])} (a torn line: a protocol run into this directory "
                       "repairs it)")
    by_controller.setdefault(row[column], []).append(row)
  return by_controller


def _write_parts(directory, table, by_controller):
  """One part per controller; parts of controllers no longer in the table go
  (their rows are not in it any more: a retired controller's are in git
  history or its archive)."""
  names = {part_name(c): c for c in by_controller}
  if len(names) != len(by_controller):
    raise ValueError(f"{directory}: two controllers share a part's file name")
  parts = os.path.join(directory, table[2])
  os.makedirs(parts, exist_ok=True)
  for file_name, controller in names.items():
    _write_part(os.path.join(parts, file_name), by_controller[controller], table)
  for file_name in os.listdir(parts):
    if file_name.endswith(SUFFIX) and file_name not in names:
      os.remove(os.path.join(parts, file_name))


def _check_manifest(directory, trials):
  """Packing a trials.csv that lacks a controller of the manifest would drop its part."""
  path = os.path.join(directory, "manifest.json")
  if not os.path.exists(path):
    return
  with open(path) as f:
    named = set(json.load(f).get("controllers", {}))
  missing, unknown = sorted(named - set(trials)), sorted(set(trials) - named)
  if missing or unknown:
    raise ValueError(f"{directory}: trials.csv does not match manifest.json (no rows of "
                     f"{', '.join(missing) or 'none'}; rows of {', '.join(unknown) or 'none'} "
                     "that it does not name): unpack before running into a packed directory")


def pack(directory):
  """Splits DIR/trials.csv and DIR/footfalls.csv into DIR/trials/ and
  DIR/footfalls/, one <controller>.csv.gz each. The tables are only read.
  Returns {controller: footfall rows written}.
  Raises:
    ValueError: if DIR lacks either table, a table is torn, or the tables do
      not match each other or the manifest.
  """
  for name in ("footfalls.csv", "trials.csv"):
    if not os.path.exists(os.path.join(directory, name)):
      raise ValueError(f"{directory} has no {name} to pack")
  with tables.exclusive(directory):
    trials = _by_controller(directory, TRIALS)
    footfalls = _by_controller(directory, FOOTFALLS)
    _check_complete(directory, [r for rows in footfalls.values() for r in rows])
    _check_manifest(directory, trials)
    _write_parts(directory, TRIALS, trials)
    _write_parts(directory, FOOTFALLS, footfalls)
  return {c: len(rows) for c, rows in footfalls.items()}


def _trial_rows(directory):
  """trials.csv's rows as dicts: the table, or its parts where it is packed."""
  path = os.path.join(directory, "trials.csv")
  if os.path.exists(path):
    with open(path, newline="") as f:
      return list(csv.DictReader(f))
  if not os.path.isdir(os.path.join(directory, tables.PACKED_TRIALS)):
    raise ValueError(f"{directory} has no trials.csv: not a results directory")
  return [dict(zip(TRIALS[1], row)) for row in read_parts(directory, TRIALS)]


def mismatches(directory, rows):
  """(trial keys whose footfall rows in `rows` are not their trials.csv
  footfall_count, keys of rows whose trial is not in trials.csv)."""
  index = [tables.FOOTFALL_COLUMNS.index(c) for c in tables.KEY_COLUMNS]
  counts = {}
  for row in rows:
    key = tuple(row[i] for i in index)
    counts[key] = counts.get(key, 0) + 1
  expected = {tables.row_key(r): int(r["footfall_count"]) for r in _trial_rows(directory)}
  wrong = sorted(k for k, n in expected.items() if counts.get(k, 0) != n)
  return wrong, sorted(set(counts) - set(expected))


def _check_complete(directory, rows):
  """Packing a table that lacks rows would overwrite the parts that hold them."""
  wrong, orphans = mismatches(directory, rows)
  if wrong or orphans:
    raise ValueError(
        f"{directory}: footfalls.csv does not match trials.csv ({len(wrong)} trials with "
        f"other footfalls than their footfall_count, {len(orphans)} footfalls of trials not "
        "in it): unpack before running into a packed directory, and let a run end or "
        "repair it before packing")


def _read_part(path, table):
  """The rows of one part. A truncated or altered gzip (its CRC and length
  are checked at its end) is a ValueError naming the file, not zlib's error."""
  try:
    return _read_raw(path, table, gzip.open)
  except (EOFError, zlib.error, gzip.BadGzipFile, UnicodeDecodeError, csv.Error) as error:
    raise ValueError(f"{path} is damaged ({type(error).__name__}: {error}); restore it "
                     f"(git checkout -- {path}) or pack it again from its {table[0]}") from None


def read_parts(directory, table=FOOTFALLS):
  """Every row of DIR/footfalls/*.csv.gz (or of `table`'s parts), parts in
  file-name order."""
  parts = os.path.join(directory, table[2])
  if not os.path.isdir(parts):
    raise ValueError(f"{directory} has no {table[2]}/ to unpack")
  rows = []
  for file_name in sorted(os.listdir(parts)):
    if file_name.endswith(SUFFIX):
      rows.extend(_read_part(os.path.join(parts, file_name), table))
  return rows


def _check_parts(directory, rows):
  """Unpacking parts that lack rows would write a footfalls.csv that a run
  then takes for complete; name the controllers whose footfalls are wrong."""
  wrong, orphans = mismatches(directory, rows)
  if wrong or orphans:
    column = tables.KEY_COLUMNS.index("controller")
    names = sorted({key[column] for key in wrong + orphans})
    raise ValueError(
        f"{directory}: {PARTS}/ does not match trials.csv ({len(wrong)} trials with other "
        f"footfalls than their footfall_count, {len(orphans)} footfalls of trials not in "
        f"it), for controller(s) {', '.join(names)}: a part is missing or stale; restore "
        f"{PARTS}/ (git checkout -- {os.path.join(directory, PARTS)})")


def _write_table(directory, table, rows):
  """Writes DIR's table from `rows` unless it exists; returns the rows written
  (0 where it held them already). A table with other rows is refused."""
  target = os.path.join(directory, table[0])
  if os.path.exists(target):
    existing = _read_raw(target, table)
    if sorted(existing) == sorted(rows):
      return 0
    raise ValueError(f"{target} exists and holds other rows than {table[2]}/ "
                     f"({len(existing)} against {len(rows)}): move it away first, or "
                     f"python -m protocols.pack {directory} if its rows are a run's new ones")
  # A unique temporary name: two readers rebuilding trials.csv at once write
  # the same bytes, and the later rename wins harmlessly.
  handle, temporary = tempfile.mkstemp(dir=directory, prefix=table[0] + ".", suffix=".tmp")
  with os.fdopen(handle, "w", newline="") as f:
    f.write(_lines([table[1]] + rows))
    f.flush()
    os.fsync(f.fileno())
  os.replace(temporary, target)
  return len(rows)


def unpack(directory):
  """Rebuilds DIR/trials.csv (where it is packed) and DIR/footfalls.csv from
  their parts. Returns the number of footfall rows written (0 when
  footfalls.csv already held them).
  Raises:
    ValueError: if there are no parts, a part is damaged, the parts do not
      match each other, or a table exists with other rows.
  """
  rows = read_parts(directory)
  _check_parts(directory, rows)
  with tables.exclusive(directory):
    if os.path.isdir(os.path.join(directory, tables.PACKED_TRIALS)):
      _write_table(directory, TRIALS, read_parts(directory, TRIALS))
    return _write_table(directory, FOOTFALLS, rows)


def trials_table(directory):
  """The path of DIR/trials.csv for a reader, rebuilt from DIR/trials/ where
  only the parts are there (a fresh checkout).

  A table older than a part is compared with the parts first: the same rows
  mark it current; other rows (parts a pull changed, or rows a run added and
  did not pack) are a ValueError, never a silent read of the wrong rows.
  """
  path = os.path.join(directory, "trials.csv")
  parts = os.path.join(directory, tables.PACKED_TRIALS)
  if not os.path.isdir(parts):
    return path
  newest = max((os.path.getmtime(os.path.join(parts, n)) for n in os.listdir(parts)
                if n.endswith(SUFFIX)), default=0.0)
  if not os.path.exists(path) or newest > os.path.getmtime(path):
    _write_table(directory, TRIALS, read_parts(directory, TRIALS))  # or refuses other rows
    os.utime(path)  # current now: the next read skips the comparison
  return path


def main(argv=None):
  parser = argparse.ArgumentParser(prog="python -m protocols.pack",
                                   description=__doc__.split("\n")[0])
  parser.add_argument("directory", help="a results directory")
  parser.add_argument("--unpack", action="store_true",
                      help="rebuild trials.csv and footfalls.csv from trials/ and footfalls/ "
                      "instead")
  args = parser.parse_args(argv)
  try:
    if args.unpack:
      count = unpack(args.directory)
      print(f"{args.directory}/footfalls.csv: " +
            (f"{count} rows written" if count else "already holds every part's rows"))
    else:
      for controller, count in sorted(pack(args.directory).items()):
        print(f"{controller}: {count} footfalls -> "
              f"{os.path.join(args.directory, PARTS, part_name(controller))}, its trials -> "
              f"{os.path.join(args.directory, tables.PACKED_TRIALS, part_name(controller))}")
  except ValueError as error:
    parser.exit(2, f"protocols.pack: {error}\n")
  except OSError as error:  # an unreadable part or an unwritable directory
    parser.exit(2, f"protocols.pack: {error.strerror or error}: {error.filename or args.directory}\n")
  return 0


if __name__ == "__main__":
  sys.exit(main())
