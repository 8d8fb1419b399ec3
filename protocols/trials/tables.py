"""The tidy tables: trials.csv (one row per trial), footfalls.csv (one row per footfall).

Both files are append-only and crash-safe. Each append is one os.write of
whole lines followed by fsync, so after a crash (even kill -9) a file holds
complete rows plus at most one partially written last line; `repair`
detects and drops that line before anything is appended again. A trial is
complete when its row is in trials.csv. Its footfall rows are written (and
synced) just before it, so footfalls whose trial row never made it are
orphans, which `drop_orphans` removes on restart: nothing is lost, repeated
or duplicated. Neither file exists before its first row: a run that fails
before any trial leaves no header-only table behind.
"""
import contextlib
import csv
import fcntl
import io
import math
import os

import numpy as np

from protocols.trials import measures
from protocols.trials import trial as trial_lib

TRIAL_COLUMNS = (
    "procedure", "apparatus", "levels", "level_index", "difficulty", "natural_value",
    "natural_unit", "controller", "trial_index", "seed", "start_distance", "lateral_offset",
    "outcome", "end_reason", "end_detail", "end_time", "end_x", "end_y", "end_z",
    "end_surface", "footfall_count", "control_steps", "stumble_count", "first_stumble_time",
    "first_stumble_part") + measures.COLUMNS
FOOTFALL_COLUMNS = (
    "procedure", "apparatus", "levels", "level_index", "difficulty", "controller",
    "trial_index", "footfall_index", "foot", "initial", "touchdown_time", "liftoff_time",
    "x", "y", "z", "toe_x", "toe_to_near_edge", "walkway_margin", "surface", "label",
    "steps_from_edge")
# Measured times and lengths, in both tables: microseconds and micrometres.
# Full precision was 17 digits of simulation noise, half of a packed part's
# bytes (visual_multi's study footfalls: 1.79 -> 0.92 MB; its trials.csv
# rows 216 -> 107 kB compressed); rows written before session 19 keep it,
# and replay accepts either (protocols/watching/replay.py).
MEASURED_DECIMALS = 6
MEASURED_TRIAL_COLUMNS = ("end_time", "end_x", "end_y", "end_z",
                          "first_stumble_time") + measures.COLUMNS
KEY_COLUMNS = ("procedure", "apparatus", "levels", "level_index", "controller", "trial_index")
# The committed form of both tables in a packed directory (protocols.pack):
# one gzip per controller, in footfalls/ and trials/.
PACKED_FOOTFALLS = "footfalls"
PACKED_TRIALS = "trials"
PACKED_SUFFIX = ".csv.gz"


def safe_name(name):
  """A controller's name as one path component."""
  return name.replace(":", "_").replace("/", "_")


def packed_part(directory, controller, table=PACKED_FOOTFALLS):
  """The path of a controller's packed footfalls (or, with `table`
  PACKED_TRIALS, trials) in results directory `directory`."""
  return os.path.join(directory, table, safe_name(controller) + PACKED_SUFFIX)


def _text(value):
  """A cell: floats at full precision (repr), NaN and None as ''."""
  if value is None or (isinstance(value, float) and math.isnan(value)):
    return ""
  if isinstance(value, bool):
    return str(int(value))
  if isinstance(value, float):
    return repr(value)
  return str(value)


def write_table(path, columns, rows):
  """Writes a whole derived table (thresholds, trajectories) atomically, cells
  as `_text` writes them: a reader never sees half a file."""
  temporary = path + ".tmp"
  with open(temporary, "w", newline="") as f:
    writer = csv.writer(f, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
      writer.writerow([_text(float(v) if isinstance(v, np.floating) else v)
                       for v in (row.get(c) for c in columns)])
  os.replace(temporary, path)


def row_key(row):
  """The trial key of a row of either table (all strings)."""
  return tuple(_text(row[c]) for c in KEY_COLUMNS)


def trial_row(result, decimals=MEASURED_DECIMALS):
  """The trials.csv row (dict) of a trial.TrialResult: its measurements (the
  end's time and place, the first stumble's time, the measures) to
  `decimals` places (None: full precision); the trial's own values in full."""
  spec, ending, apparatus = result.spec, result.ending, result.apparatus
  row = dict(
      procedure=spec.procedure, apparatus=spec.apparatus, levels=spec.num_levels,
      level_index=spec.level_index, difficulty=spec.difficulty,
      natural_value=apparatus.natural_value, natural_unit=apparatus.natural_unit,
      controller=result.controller, trial_index=spec.trial_index, seed=spec.seed,
      start_distance=spec.start_distance, lateral_offset=spec.lateral_offset,
      outcome=ending.outcome, end_reason=ending.reason, end_detail=ending.detail,
      end_time=ending.time, end_x=ending.x, end_y=ending.y, end_z=ending.z,
      end_surface=ending.surface, footfall_count=len(result.footfalls),
      control_steps=result.control_steps)
  stumbles = result.stumbles or trial_lib.Stumbles()
  row.update(stumble_count=stumbles.count, first_stumble_time=stumbles.first_time,
             first_stumble_part=stumbles.first_part)
  row.update(result.measures)
  for column in MEASURED_TRIAL_COLUMNS:
    row[column] = _rounded(row[column], decimals)
  return row


def _rounded(value, decimals):
  if decimals is None or not isinstance(value, (float, np.floating)):
    return value
  return round(float(value), decimals)


def footfall_rows(result, decimals=MEASURED_DECIMALS):
  """The footfalls.csv rows (dicts) of a trial.TrialResult: times (s) and
  lengths (m) to `decimals` places (None: full precision)."""
  spec = result.spec
  rows = []
  for i, f in enumerate(result.footfalls):
    measured = dict(
        touchdown_time=f.touchdown_time, liftoff_time=f.liftoff_time, x=f.x, y=f.y, z=f.z,
        toe_x=f.toe_x, toe_to_near_edge=f.toe_x - result.apparatus.near_edge_x,
        walkway_margin=result.apparatus.walkway_margin(f.y))
    rows.append(dict(
        procedure=spec.procedure, apparatus=spec.apparatus, levels=spec.num_levels,
        level_index=spec.level_index, difficulty=spec.difficulty, controller=result.controller,
        trial_index=spec.trial_index, footfall_index=i, foot=f.foot, initial=f.initial,
        **{name: _rounded(value, decimals) for name, value in measured.items()},
        surface=f.surface, label=f.label, steps_from_edge=f.steps_from_edge))
  return rows


class AppendOnlyCsv:
  """A CSV file with a fixed header, appended to in whole, synced lines."""

  def __init__(self, path, columns):
    self.path = path
    self.columns = tuple(columns)

  def _line(self, values):
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(values)
    return buffer.getvalue()

  def repair(self):
    """Creates the file with its header, or drops a partial last line.

    Returns the number of bytes dropped.
    Raises:
      ValueError: if the header is not this table's, or a row before the
        last has the wrong number of fields (not a crash: corruption).
    """
    header = self._line(self.columns).encode()
    if not os.path.exists(self.path) or os.path.getsize(self.path) == 0:
      self._write_new(header)
      return 0
    with open(self.path, "rb") as f:
      data = f.read()
    keep = data.rfind(b"\n") + 1  # whole lines only
    if keep < len(header):  # not even the header survived
      self._write_new(header)
      return len(data)
    if not data.startswith(header):
      raise ValueError(f"{self.path}: header is not {', '.join(self.columns)}; "
                       "these results were written by another version: use another --out")
    lines = data[len(header):keep].decode().splitlines()
    for number, fields in enumerate(csv.reader(lines), start=2):
      if len(fields) != len(self.columns):
        if number - 1 == len(lines):  # a torn last line that ended in a newline
          keep -= len(lines[-1].encode()) + 1
        else:
          raise ValueError(f"{self.path}: line {number} has {len(fields)} fields, "
                           f"expected {len(self.columns)}")
    if keep < len(data):
      with open(self.path, "r+b") as f:
        f.truncate(keep)
        os.fsync(f.fileno())
    return len(data) - keep

  def _write_new(self, header):
    self._atomic_write(header)

  def _atomic_write(self, data):
    temporary = self.path + ".tmp"
    with open(temporary, "wb") as f:
      f.write(data)
      f.flush()
      os.fsync(f.fileno())
    os.replace(temporary, self.path)
    _sync_directory(os.path.dirname(os.path.abspath(self.path)))

  def rows(self):
    """Every row, as dicts of strings (none if the file is not there yet)."""
    if not os.path.exists(self.path):
      return
    with open(self.path, newline="") as f:
      yield from csv.DictReader(f)

  def append(self, rows):
    """Appends rows (dicts) as one write, then flushes them to disk; the
    file, with its header, is made by the first."""
    if not rows:
      return
    if not os.path.exists(self.path):
      self.repair()
    data = "".join(self._line([_text(r[c]) for c in self.columns]) for r in rows).encode()
    fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
    try:
      view = memoryview(data)
      while view:
        view = view[os.write(fd, view):]
      os.fsync(fd)
    finally:
      os.close(fd)

  def keep_only(self, keep):
    """Rewrites the file atomically with the rows for which keep(row) holds.

    Returns the number of rows dropped."""
    kept, dropped = [self._line(self.columns)], 0
    for row in self.rows():
      if keep(row):
        kept.append(self._line([row[c] for c in self.columns]))
      else:
        dropped += 1
    if dropped:
      self._atomic_write("".join(kept).encode())
    return dropped


def _sync_directory(path):
  fd = os.open(path, os.O_RDONLY)
  try:
    os.fsync(fd)
  finally:
    os.close(fd)


@contextlib.contextmanager
def exclusive(directory):
  """Holds results directory `directory` for one writer at a time.

  Two runs appending to the same tables would run the same missing trials
  twice and write each twice. The lock is flock on the directory itself: no
  file is left behind, and the kernel drops it when the holder dies, even
  by kill -9, so a crashed run never blocks its rerun.

  Raises:
    ValueError: if another process holds it.
  """
  os.makedirs(directory, exist_ok=True)
  fd = os.open(directory, os.O_RDONLY)
  try:
    try:
      fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
      raise ValueError(f"{directory}: another run is writing these results; let it end "
                       "(or stop it), then run again") from None
    yield
  finally:
    os.close(fd)  # releases the lock


class Results:
  """The two tables of one results directory."""

  def __init__(self, directory):
    os.makedirs(directory, exist_ok=True)
    self.directory = directory
    self.trials = AppendOnlyCsv(os.path.join(directory, "trials.csv"), TRIAL_COLUMNS)
    self.footfalls = AppendOnlyCsv(os.path.join(directory, "footfalls.csv"), FOOTFALL_COLUMNS)

  def open(self):
    """Repairs both files after a crash; returns the set of completed trial keys.

    Raises:
      ValueError: if a table is packed (protocols.pack) and not unpacked:
        trials appended now would start a table without the parts' rows.
    """
    for table, packed in ((self.trials, PACKED_TRIALS), (self.footfalls, PACKED_FOOTFALLS)):
      if not os.path.exists(table.path) and os.path.isdir(os.path.join(self.directory, packed)):
        raise ValueError(f"{self.directory}: {os.path.basename(table.path)} is packed in "
                         f"{packed}/; python -m protocols.pack --unpack {self.directory} first")
    for table in (self.trials, self.footfalls):
      if os.path.exists(table.path):  # made by the first row, not before (module)
        table.repair()
    completed = set()
    for row in self.trials.rows():
      key = row_key(row)
      if key in completed:
        raise ValueError(f"{self.trials.path}: trial {key} is there twice")
      completed.add(key)
    self.footfalls.keep_only(lambda row: row_key(row) in completed)
    return completed

  def record(self, result):
    """Writes one trial: its footfalls first, then the row that completes it."""
    self.footfalls.append(footfall_rows(result))
    self.trials.append([trial_row(result)])


def read_trials(path):
  """trials.csv as a list of dicts with numbers parsed ('' -> NaN)."""
  text = {"procedure", "apparatus", "natural_unit", "controller", "outcome", "end_reason",
          "end_detail", "end_surface", "first_stumble_part"}
  integer = {"levels", "level_index", "trial_index", "seed", "footfall_count", "control_steps",
             "stumble_count"}
  rows = []
  with open(path, newline="") as f:
    for row in csv.DictReader(f):
      parsed = {}
      for column, value in row.items():
        if column in text:
          parsed[column] = value
        elif column in integer:
          parsed[column] = int(value)
        else:
          parsed[column] = float(value) if value != "" else math.nan
      rows.append(parsed)
  return rows
