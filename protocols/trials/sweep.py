"""The sweep: every missing trial of some procedures and controllers, run in parallel
and recorded as it completes (resumable: tables.Results), with the progress bar and
the summary table that `python -m protocols.run` prints."""
import contextlib
import dataclasses
import math
import os
import sys
import time

from protocols.trials import executor as executor_lib
from protocols.trials import manifest as manifest_lib
from protocols.trials import measures, tables

DEFAULT_BACKEND = executor_lib.DEFAULT_BACKEND
BANDS = 5


def plan(procedure_list, controller_refs, completed, workers=1):
  """The chunks of trials not yet in `completed` (a set of tables.row_key's).

  Levels are split in halves while there are fewer chunks than workers,
  so that small runs still use every core.
  """
  chunks = []
  for procedure in procedure_list:
    for level in range(procedure.num_levels):
      for ref in controller_refs:
        missing = tuple(t for t in range(procedure.trials_per_level)
                        if _key(procedure, level, ref.name, t) not in completed)
        if missing:
          chunks.append(executor_lib.Chunk(procedure, ref, level, missing))
  while 0 < len(chunks) < workers and max(len(c.trial_indices) for c in chunks) > 1:
    biggest = max(chunks, key=lambda c: len(c.trial_indices))
    half = len(biggest.trial_indices) // 2
    i = chunks.index(biggest)
    chunks[i:i + 1] = [dataclasses.replace(biggest, trial_indices=biggest.trial_indices[:half]),
                       dataclasses.replace(biggest, trial_indices=biggest.trial_indices[half:])]
  return chunks


def _key(procedure, level, controller, trial_index):
  spec = dict(procedure=procedure.name, apparatus=procedure.apparatus,
              levels=procedure.num_levels, level_index=level, controller=controller,
              trial_index=trial_index)
  return tables.row_key(spec)


# --- Progress and summary. ------------------------------------------------------

def _duration(seconds):
  if not math.isfinite(seconds):
    return "?"
  seconds = int(round(seconds))
  hours, rest = divmod(seconds, 3600)
  return f"{hours}h{rest // 60:02d}m" if hours else f"{rest // 60}m{rest % 60:02d}s"


class Progress:
  """A one-line progress bar: trials done, trials/s, time left."""

  def __init__(self, total, done, stream=sys.stderr, enabled=True):
    self.total, self.done, self._new = total, done, 0
    self._stream, self._enabled = stream, enabled
    self._started = self._shown = time.monotonic()
    self._tty = hasattr(stream, "isatty") and stream.isatty()
    self._show(force=True)

  def text(self):
    elapsed = time.monotonic() - self._started
    rate = self._new / elapsed if elapsed > 0 and self._new else math.nan
    left = (self.total - self.done) / rate if rate > 0 else math.nan
    filled = int(30 * self.done / self.total) if self.total else 30
    return (f"[{'#' * filled}{'.' * (30 - filled)}] {self.done}/{self.total} trials"
            f" | {rate:.2f} trials/s | left {_duration(left)}")

  def advance(self):
    self.done += 1
    self._new += 1
    self._show()

  def _show(self, force=False):
    now = time.monotonic()
    if not self._enabled or not (force or now - self._shown >= (0.2 if self._tty else 10)):
      return
    self._shown = now
    self._stream.write(("\r" if self._tty else "") + self.text() + ("" if self._tty else "\n"))
    self._stream.flush()

  def close(self):
    self._show(force=True)
    if self._enabled and self._tty:
      self._stream.write("\n")


def _mean(values):
  finite = [v for v in values if math.isfinite(v)]
  return sum(finite) / len(finite) if finite else math.nan


def summary(rows, bands=BANDS):
  """A text table per procedure, controller and difficulty band."""
  lines = [f"{'procedure':<10} {'controller':<18} {'difficulty':<10} {'trials':>6} "
           f"{'success % [95% CI]':>19} {'on/over m/s':>11} {'last 2 m/s':>10} "
           f"{'placement m':>11}"]
  groups = {}
  for row in rows:
    band = min(int(row["difficulty"] * bands), bands - 1)
    groups.setdefault((row["procedure"], row["controller"], band), []).append(row)
  for (procedure, controller, band), members in sorted(groups.items()):
    rate = measures.success_rate(r["outcome"] for r in members)
    span = f"{band / bands:.1f}-{(band + 1) / bands:.1f}"
    lines.append(
        f"{procedure:<10} {controller[:18]:<18} {span:<10} {rate.trials:>6} "
        f"{f'{100 * rate.rate:5.1f} [{100 * rate.lo:3.0f},{100 * rate.hi:4.0f}]':>19} "
        f"{_mean([r['speed_on_obstacle'] for r in members]):>11.3f} "
        f"{_mean([r['approach_speed'] for r in members]):>10.3f} "
        f"{_mean([r['last_step_placement'] for r in members]):>11.3f}")
  return "\n".join(lines)


# --- The command. -----------------------------------------------------------------

def run(procedure_list, controller_refs, out, workers, backend=DEFAULT_BACKEND,
        progress=True, argv=None, executor="local", address=None):
  """Runs every missing trial; returns the trial rows of these procedures and controllers.

  `executor` 'local' runs `workers` processes here (None: one per core);
  'ray' runs Ray actors (`workers` None: the cluster's CPUs) on a local Ray
  or, with `address`, on a cluster. Either writes the same rows.
  """
  if executor not in ("local", "ray"):
    raise ValueError(f"executor must be 'local' or 'ray', got {executor!r}")
  if address is not None and executor != "ray":
    raise ValueError("an address is a Ray cluster's: it goes with executor 'ray'")
  if executor == "ray":
    from agents import ray_runtime  # pylint: disable=import-outside-toplevel
    ray_runtime.import_ray()  # before any file is touched: a clear error if missing
  with results_directory(out):
    return _run_holding(procedure_list, controller_refs, out, workers, backend, progress,
                        argv, executor, address)


@contextlib.contextmanager
def results_directory(out):
  """Holds results directory `out` (tables.exclusive), made if need be; if
  what runs inside fails and leaves the directory it made empty, removes it:
  a refused or failed run leaves nothing behind.

  Raises:
    ValueError: if `out` is a file or cannot be made, or another run holds it.
  """
  if os.path.exists(out) and not os.path.isdir(out):
    raise ValueError(f"--out {out} is a file, not a directory: name a results directory")
  made = not os.path.exists(out)
  try:
    os.makedirs(out, exist_ok=True)
  except OSError as error:  # under /sys or /proc, read-only, no permission
    raise ValueError(f"--out {out}: cannot make a results directory there "
                     f"({os_message(error)})") from None
  try:
    with tables.exclusive(out):
      yield
  except BaseException:
    if made and os.path.isdir(out) and not os.listdir(out):
      os.rmdir(out)
    raise


def _run_holding(procedure_list, controller_refs, out, workers, backend, progress, argv,
                 executor, address):
  results = tables.Results(out)
  completed = results.open()
  # Checks now whether the run is refused; writes as controllers produce rows.
  recorder = open_manifest(out, procedure_list, controller_refs, backend, argv, completed)
  chunks = plan(procedure_list, controller_refs, completed, workers or os.cpu_count() or 1)
  total = sum(p.num_trials for p in procedure_list) * len(controller_refs)
  bar = Progress(total, total - sum(len(c.trial_indices) for c in chunks), enabled=progress)
  if executor == "ray":
    stream = executor_lib.execute_on_ray(chunks, backend, workers, address)
  else:
    stream = executor_lib.execute(chunks, backend, workers or os.cpu_count() or 1)
  try:
    for result in stream:
      recorder.record(result.controller)
      results.record(result)
      bar.advance()
  finally:
    bar.close()
  return read_rows(results.trials.path, procedure_list, controller_refs)


def open_manifest(out, procedure_list, controller_refs, backend, argv, completed):
  """The run's manifest_lib.Recorder for `out`, whose rows have trial keys
  `completed`; one replication seed for all the procedures.

  Raises:
    ValueError: if the procedures have several seeds, or the run is refused.
  """
  seeds = sorted({p.replication_seed for p in procedure_list})
  if len(seeds) > 1:
    raise ValueError(f"one run has one replication seed, these procedures have {seeds}")
  column = tables.KEY_COLUMNS.index("controller")
  with_rows = {key[column] for key in completed}
  new = manifest_lib.build(procedure_list, controller_refs, backend, argv,
                           seeds[0] if seeds else 0)
  return manifest_lib.Recorder(os.path.join(out, "manifest.json"), new, with_rows)


def run_adaptive(procedure_list, controller_refs, out, backend, progress, argv, restore_all):
  """Runs or resumes adaptive procedures (staircase, QUEST+) and returns their
  rows, as `run` does. Each (procedure, controller)'s next trial depends on
  the answers so far, so the trials run one at a time, in this process.

  restore_all(procedure_list, controller_refs, out) -> [(procedure, name,
  adaptive)]: each adaptive rebuilt from the rows already written, with
  `finished`, `next_trial` (level_index, trial_index), `record(success)`,
  `history` and `budget`.
  """
  with results_directory(out):
    results = tables.Results(out)
    completed = results.open()
    # As protocols.run: refused now, written as controllers produce rows.
    recorder = open_manifest(out, procedure_list, controller_refs, backend, argv, completed)
    refs = {ref.name: ref for ref in controller_refs}
    adaptives = restore_all(procedure_list, controller_refs, out)
    # The bar counts the whole budget of each unfinished procedure; one that
    # decides earlier gives its unused trials back.
    planned = lambda a: len(a.history) if a.finished else max(a.budget, len(a.history))
    bar = Progress(sum(planned(a) for _, _, a in adaptives),
                   sum(len(a.history) for _, _, a in adaptives), enabled=progress)
    worker = None
    try:
      for procedure, name, adaptive in adaptives:
        expected = planned(adaptive)
        while not adaptive.finished:
          trial = adaptive.next_trial
          if worker is None:  # only when a trial is due: a finished run imports nothing
            worker = executor_lib.Worker(backend)
          chunk = executor_lib.Chunk(procedure, refs[name], trial.level_index,
                                     (trial.trial_index,))
          result = worker.run_one(chunk)
          recorder.record(result.controller)
          results.record(result)
          adaptive.record(result.ending.outcome == "success")
          bar.advance()
        bar.total -= expected - len(adaptive.history)
    finally:
      bar.close()
  return read_rows(results.trials.path, procedure_list, controller_refs)


def read_rows(path, procedure_list, controller_refs):
  """The trials.csv rows (tables.read_trials) of these procedures and
  controllers; none if the table is not there (no trial has run)."""
  if not os.path.exists(path):
    return []
  wanted = {(p.name, p.num_levels) for p in procedure_list}
  names = {r.name for r in controller_refs}
  return [r for r in tables.read_trials(path)
          if (r["procedure"], r["levels"]) in wanted and r["controller"] in names]


def os_message(error):
  """An OSError in words, with the path it concerns ('Permission denied: /sys/x')."""
  where = error.filename if error.filename is not None else ""
  return f"{error.strerror or error}" + (f": {where}" if where else "")
