"""`python -m protocols.pack DIR` / `--unpack DIR`: footfalls.csv as one file per controller.

footfalls.csv is the largest table (tens of MB at the study size) and a
committed compressed copy of it changes whole whenever any one controller's
rows are rerun. Packing writes `DIR/footfalls/<controller>.csv.gz`, one per
controller, each byte-for-byte reproducible (gzip with no name and no
time), so a rerun of one controller changes one small file and the others
keep their bytes. Unpacking rebuilds footfalls.csv from the parts, for a
replay, a carpet or a resumed run.

Pack holds the directory as a protocol run does (tables.exclusive). Unpack
never overwrites rows: an existing footfalls.csv is left alone when it holds
the parts' rows already, and refused when it holds anything else. It checks
the parts against trials.csv first, as pack checks the table: a damaged
part, a missing one, or any trial whose footfalls are not its footfall_count
is refused, and nothing is written.
"""
import argparse
import csv
import gzip
import io
import os
import sys
import zlib

from protocols.trials import tables

PARTS = tables.PACKED_FOOTFALLS
SUFFIX = tables.PACKED_SUFFIX


def part_name(controller):
  """The file name of a controller's part (its name, made safe for a path)."""
  return os.path.basename(tables.packed_part("", controller))


def _lines(rows):
  buffer = io.StringIO()
  writer = csv.writer(buffer, lineterminator="\n")
  for row in rows:
    writer.writerow(row)
  return buffer.getvalue()


def _read_raw(path, opener=open):
  """(header, rows as lists of strings) of a footfalls table."""
  with opener(path, "rt", newline="") as f:
    reader = csv.reader(f)
    header = tuple(next(reader, ()))
    if header != tables.FOOTFALL_COLUMNS:
      raise ValueError(f"{path}: header is not footfalls.csv's "
                       f"({', '.join(tables.FOOTFALL_COLUMNS)})")
    return list(reader)


def _write_part(path, rows):
  """Writes one part atomically; the same rows always give the same bytes."""
  data = _lines([tables.FOOTFALL_COLUMNS] + rows).encode()
  temporary = path + ".tmp"
  with open(temporary, "wb") as raw:
    with gzip.GzipFile(filename="", mode="wb", fileobj=raw, compresslevel=9, mtime=0) as f:
      f.write(data)
    raw.flush()
    os.fsync(raw.fileno())
  os.replace(temporary, path)


def pack(directory):
  """Splits DIR/footfalls.csv into DIR/footfalls/<controller>.csv.gz.

  footfalls.csv itself is only read. Parts of controllers no longer in
  footfalls.csv are removed (their rows are not in the table any more: a
  retired controller's are in git history or its archive).
  Returns {controller: rows written}.
  Raises:
    ValueError: if DIR has no footfalls.csv or it is not a footfalls table.
  """
  source = os.path.join(directory, "footfalls.csv")
  if not os.path.exists(source):
    raise ValueError(f"{directory} has no footfalls.csv to pack")
  column = tables.FOOTFALL_COLUMNS.index("controller")
  with tables.exclusive(directory):
    by_controller = {}
    for number, row in enumerate(_read_raw(source), start=2):
      if len(row) != len(tables.FOOTFALL_COLUMNS):
        raise ValueError(f"{source}: line {number} has {len(row)} fields, expected "
                         f"{len(tables.FOOTFALL_COLUMNS)} (a torn line: a protocol run "
                         "into this directory repairs it)")
      by_controller.setdefault(row[column], []).append(row)
    _check_complete(directory, [r for rows in by_controller.values() for r in rows])
    names = {part_name(c): c for c in by_controller}
    if len(names) != len(by_controller):
      raise ValueError(f"{directory}: two controllers share a part's file name")
    parts = os.path.join(directory, PARTS)
    os.makedirs(parts, exist_ok=True)
    for file_name, controller in names.items():
      _write_part(os.path.join(parts, file_name), by_controller[controller])
    for file_name in os.listdir(parts):
      if file_name.endswith(SUFFIX) and file_name not in names:
        os.remove(os.path.join(parts, file_name))
  return {c: len(rows) for c, rows in by_controller.items()}


def mismatches(directory, rows):
  """(trial keys whose footfall rows in `rows` are not their trials.csv
  footfall_count, keys of rows whose trial is not in trials.csv)."""
  trials_path = os.path.join(directory, "trials.csv")
  if not os.path.exists(trials_path):
    raise ValueError(f"{directory} has no trials.csv: not a results directory")
  index = [tables.FOOTFALL_COLUMNS.index(c) for c in tables.KEY_COLUMNS]
  counts = {}
  for row in rows:
    key = tuple(row[i] for i in index)
    counts[key] = counts.get(key, 0) + 1
  with open(trials_path, newline="") as f:
    expected = {tables.row_key(r): int(r["footfall_count"]) for r in csv.DictReader(f)}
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


def _read_part(path):
  """The rows of one part. A truncated or altered gzip (its CRC and length
  are checked at its end) is a ValueError naming the file, not zlib's error."""
  try:
    return _read_raw(path, gzip.open)
  except (EOFError, zlib.error, gzip.BadGzipFile, UnicodeDecodeError, csv.Error) as error:
    raise ValueError(f"{path} is damaged ({type(error).__name__}: {error}); restore it "
                     f"(git checkout -- {path}) or pack it again from its footfalls.csv") from None


def read_parts(directory):
  """Every row of DIR/footfalls/*.csv.gz, parts in file-name order."""
  parts = os.path.join(directory, PARTS)
  if not os.path.isdir(parts):
    raise ValueError(f"{directory} has no {PARTS}/ to unpack")
  rows = []
  for file_name in sorted(os.listdir(parts)):
    if file_name.endswith(SUFFIX):
      rows.extend(_read_part(os.path.join(parts, file_name)))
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


def unpack(directory):
  """Rebuilds DIR/footfalls.csv from its parts.

  Returns the number of rows written (0 when footfalls.csv already held them).
  Raises:
    ValueError: if there are no parts, a part is damaged, the parts do not
      match trials.csv, or footfalls.csv exists with other rows.
  """
  rows = read_parts(directory)
  _check_parts(directory, rows)
  target = os.path.join(directory, "footfalls.csv")
  with tables.exclusive(directory):
    if os.path.exists(target):
      existing = _read_raw(target)
      if sorted(existing) == sorted(rows):
        return 0
      raise ValueError(f"{target} exists and holds other rows than {PARTS}/ "
                       f"({len(existing)} against {len(rows)}): move it away first")
    temporary = target + ".tmp"
    with open(temporary, "w", newline="") as f:
      f.write(_lines([tables.FOOTFALL_COLUMNS] + rows))
      f.flush()
      os.fsync(f.fileno())
    os.replace(temporary, target)
  return len(rows)


def main(argv=None):
  parser = argparse.ArgumentParser(prog="python -m protocols.pack",
                                   description=__doc__.split("\n")[0])
  parser.add_argument("directory", help="a results directory")
  parser.add_argument("--unpack", action="store_true",
                      help="rebuild footfalls.csv from footfalls/ instead")
  args = parser.parse_args(argv)
  try:
    if args.unpack:
      count = unpack(args.directory)
      print(f"{args.directory}/footfalls.csv: " +
            (f"{count} rows written" if count else "already holds every part's rows"))
    else:
      for controller, count in sorted(pack(args.directory).items()):
        print(f"{controller}: {count} footfalls -> "
              f"{os.path.join(args.directory, PARTS, part_name(controller))}")
  except ValueError as error:
    parser.exit(2, f"protocols.pack: {error}\n")
  except OSError as error:  # an unreadable part or an unwritable directory
    parser.exit(2, f"protocols.pack: {error.strerror or error}: {error.filename or args.directory}\n")
  return 0


if __name__ == "__main__":
  sys.exit(main())
