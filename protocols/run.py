"""`python -m protocols.run slopes|dropoffs|gaps|bridges|all`: run the study's trials.

  python -m protocols.run slopes [--controllers all|controllers/blind,...]
      [--size quick|study|full] [--levels N --trials M] [--workers K] [--out results/]
      [--seed N] [--executor local|ray [--address auto|HOST:PORT]]

With no --controllers it tests the study's comparison on that obstacle:
framework_blind (the blind base), the obstacle's single-test controller
(visual_single_<obstacle>) and visual_multi, from the shipped controllers;
`all` as the procedure tests the four single-test ones beside the other
two. `--controllers all` tests every shipped controller. `--seed N` (N >= 1)
is a replication: every trial gets a fresh seed derived from N
(protocols.procedures); the default, 0, is the study's seeds. A results
directory holds one seed (manifest.json records it) and refuses another.

Trials run in parallel over K workers (default: all cores), grouped by
difficulty level so that each worker compiles one model per level: local
processes, or with `--executor ray` Ray actors on this machine or a cluster
(protocols.ray_executor; docs/cluster.md). The
run is resumable: trials.csv and footfalls.csv are append-only, each trial's
rows synced to disk as it completes (protocols.tables); a rerun after any
interruption, kill -9 included, repairs the files and runs only the trials
that are missing. At the end it prints a summary per controller and
difficulty band and draws the figure (protocols.figure).
"""
import argparse
import contextlib
import dataclasses
import importlib
import json
import math
import multiprocessing
import os
import queue
import sys
import time
import traceback
from typing import Tuple

import agents
from protocols import controllers as controllers_lib
from protocols import manifest as manifest_lib
from protocols import measures, procedures, tables, trial

DEFAULT_BACKEND = "protocols.trial:make_world_scene"
BANDS = 5


@dataclasses.dataclass(frozen=True)
class Chunk:
  """Trials of one controller at one level: one scene (one compile) serves them."""
  procedure: procedures.Procedure
  controller: controllers_lib.ControllerRef
  level_index: int
  trial_indices: Tuple[int, ...]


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
          chunks.append(Chunk(procedure, ref, level, missing))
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


# --- Running chunks. -----------------------------------------------------------

class _Worker:
  """Runs chunks; keeps its controllers and its last scene."""

  def __init__(self, backend):
    self._make_scene = agents.import_entry(backend)
    self._controllers = {}
    self._scene_key, self._scene = None, None

  def run(self, chunk):
    ref = chunk.controller
    if ref.name not in self._controllers:
      self._controllers[ref.name] = controllers_lib.load(ref)
    controller = self._controllers[ref.name]
    task = controllers_lib.task_name(controller)
    options = controllers_lib.task_options(controller)
    key = (manifest_lib.procedure_key(chunk.procedure), chunk.level_index, task,
           json.dumps(options, sort_keys=True))
    if key != self._scene_key:
      self._scene = None  # free the old model before compiling the next
      # Options only when there are some: a backend may take three arguments.
      self._scene = self._make_scene(chunk.procedure, chunk.level_index, task,
                                     *([options] if options else []))
      self._scene_key = key
    for trial_index in chunk.trial_indices:
      spec = chunk.procedure.trial(chunk.level_index, trial_index)
      yield trial.run_trial(self._scene, controller, spec, chunk.procedure, ref.name)


def _die_with_parent(parent):
  """Asks Linux to kill this worker if the runner dies (even by kill -9)."""
  try:
    import ctypes  # pylint: disable=import-outside-toplevel
    import signal  # pylint: disable=import-outside-toplevel
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
  except (OSError, AttributeError):
    pass  # not Linux: the parent check between trials still stops the worker
  if os.getppid() != parent:
    os._exit(1)


def _worker_main(backend, tasks, results, parent):
  _die_with_parent(parent)
  try:
    worker = _Worker(backend)
    while True:
      chunk = tasks.get()
      if chunk is None:
        break
      for result in worker.run(chunk):
        if os.getppid() != parent:
          os._exit(1)
        results.put(("result", result))
    results.put(("done", None))
  except (ValueError, ImportError) as error:
    # Bad input (a controller that cannot be built): its message, as the
    # runner's own process would give it, not a worker's traceback.
    results.put(("refused", str(error)))
  except BaseException:  # pylint: disable=broad-except
    results.put(("error", traceback.format_exc()))


def execute(chunks, backend, workers):
  """Yields trial.TrialResult's as they complete, from `workers` processes."""
  if workers <= 1 or len(chunks) <= 1:
    worker = _Worker(backend)
    for chunk in chunks:
      yield from worker.run(chunk)
    return
  # One thread per worker: K workers already fill K cores.
  for variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(variable, "1")
  os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false "
                        "intra_op_parallelism_threads=1")
  context = multiprocessing.get_context("spawn")  # fork and JAX do not mix
  tasks, results = context.Queue(), context.Queue()
  workers = min(workers, len(chunks))
  for chunk in chunks:
    tasks.put(chunk)
  for _ in range(workers):
    tasks.put(None)
  processes = [context.Process(target=_worker_main, daemon=True,
                               args=(backend, tasks, results, os.getpid()))
               for _ in range(workers)]
  for process in processes:
    process.start()
  try:
    finished = 0
    while finished < workers:
      try:
        kind, payload = results.get(timeout=1.0)
      except queue.Empty:
        dead = [p.exitcode for p in processes if p.exitcode not in (None, 0)]
        if dead:
          raise RuntimeError(f"a trial worker died (exit code {dead[0]})") from None
        continue
      if kind == "refused":
        raise ValueError(payload)
      if kind == "error":
        raise RuntimeError(f"a trial worker failed:\n{payload}")
      if kind == "done":
        finished += 1
      else:
        yield payload
  finally:
    for process in processes:
      if process.is_alive():
        process.terminate()
    for process in processes:
      process.join(timeout=10)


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
                     f"({_os_message(error)})") from None
  try:
    with tables.exclusive(out):
      yield
  except BaseException:
    if made and os.path.isdir(out) and not os.listdir(out):
      os.rmdir(out)
    raise


def _run_holding(procedure_list, controller_refs, out, workers, backend, progress, argv,
                 executor, address):
  if executor == "ray":
    from protocols import ray_executor  # pylint: disable=import-outside-toplevel
  results = tables.Results(out)
  completed = results.open()
  # Checks now whether the run is refused; writes as controllers produce rows.
  recorder = open_manifest(out, procedure_list, controller_refs, backend, argv, completed)
  chunks = plan(procedure_list, controller_refs, completed, workers or os.cpu_count() or 1)
  total = sum(p.num_trials for p in procedure_list) * len(controller_refs)
  bar = Progress(total, total - sum(len(c.trial_indices) for c in chunks), enabled=progress)
  if executor == "ray":
    stream = ray_executor.execute(chunks, backend, workers, address)
  else:
    stream = execute(chunks, backend, workers or os.cpu_count() or 1)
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


def read_rows(path, procedure_list, controller_refs):
  """The trials.csv rows (tables.read_trials) of these procedures and
  controllers; none if the table is not there (no trial has run)."""
  if not os.path.exists(path):
    return []
  wanted = {(p.name, p.num_levels) for p in procedure_list}
  names = {r.name for r in controller_refs}
  return [r for r in tables.read_trials(path)
          if (r["procedure"], r["levels"]) in wanted and r["controller"] in names]


# --- Which controllers. ------------------------------------------------------------

# The study's comparison on one obstacle, around its single-test controller.
BASE_CONTROLLER = "framework_blind"
SINGLE_TEST = "visual_single_{}"
MULTI_TEST = "visual_multi"
ALL = "all"  # --controllers all: every shipped controller


def comparison(procedure_names):
  """The shipped controllers' names a run of `procedure_names` tests by
  default: the blind base, each obstacle's single-test controller, the
  multi-test one."""
  return ([BASE_CONTROLLER] + [SINGLE_TEST.format(n) for n in procedure_names]
          + [MULTI_TEST])


def controller_refs(text, procedure_names):
  """ControllerRefs for --controllers `text` (None: not given).

  None: the study's comparison (`comparison`) among the shipped controllers;
  'all': every shipped controller; else comma-separated specs
  (controllers_lib.resolve), 'all' among them standing for every shipped one.

  Raises:
    ValueError: for an empty list or name, a default controller that is not
      shipped, or a spec resolve refuses.
  """
  if text is None:
    shipped = controllers_lib.shipped_dir()
    names = comparison(procedure_names)
    missing = [n for n in names
               if not os.path.isfile(os.path.join(shipped, n, "controller.json"))]
    if missing:
      raise ValueError(f"the study's comparison for {', '.join(procedure_names)} needs "
                       f"{', '.join(missing)}, which {shipped} does not hold; pass "
                       f"--controllers all (every controller there) or --controllers DIR,... "
                       f"(or set {controllers_lib.CONTROLLERS_VARIABLE})")
    return controllers_lib.resolve([os.path.join(shipped, n) for n in names])
  if not text.strip():
    raise ValueError("--controllers is empty: name controllers, or leave it out for the "
                     "study's comparison, or say --controllers all")
  specs = [spec.strip() for spec in text.split(",")]
  if not all(specs):
    raise ValueError(f"--controllers {text!r} has an empty name between its commas")
  expanded = []
  for spec in specs:
    if spec == ALL:
      expanded.extend(controllers_lib.shipped_specs())
    else:
      expanded.append(spec)
  return controllers_lib.resolve(expanded)


def _parser():
  parser = argparse.ArgumentParser(prog="python -m protocols.run",
                                   description=__doc__.split("\n")[0])
  parser.add_argument("procedure", choices=procedures.NAMES + ("all",))
  parser.add_argument("--controllers", help="comma-separated controller directories, "
                      "python:package.module:factory (an outside controller) or scripted:zero; "
                      "'all': every shipped controller (controllers/ or "
                      "$CASSIE_SUITE_CONTROLLERS); default: the study's comparison for the "
                      "obstacle: framework_blind, visual_single_<obstacle>, visual_multi")
  parser.add_argument("--size", choices=tuple(procedures.SIZES), default=procedures.DEFAULT_SIZE,
                      help="quick: 11 levels x 5 trials; study: 21 x 20; full: the study's "
                      "101 x 50")
  parser.add_argument("--levels", type=int, help="number of difficulty levels (overrides --size)")
  parser.add_argument("--trials", type=int, help="trials per level (overrides --size)")
  parser.add_argument("--workers", type=int, default=None,
                      help="workers at once (default: this machine's cores; with --executor "
                      "ray, the cluster's CPUs)")
  parser.add_argument("--executor", choices=("local", "ray"), default="local",
                      help="local (default): worker processes on this machine; ray: Ray "
                      "actors (pip install -e \".[ray]\"), on a local Ray or the cluster at "
                      "--address")
  parser.add_argument("--address", help="with --executor ray: a running cluster ('auto' or "
                      "HOST:PORT); default: start a local Ray sized to --workers")
  parser.add_argument("--out", default="results")
  parser.add_argument("--seed", type=int, default=0,
                      help="replication seed: N >= 1 gives every trial a fresh seed derived "
                      "from N (a results directory holds one seed); default 0: the study's "
                      "seeds")
  parser.add_argument("--backend", default=DEFAULT_BACKEND,
                      help="module:function making a scene per level (default: the world; "
                      "protocols.fake_world:make_scene is a physics-free stand-in)")
  parser.add_argument("--no-figure", action="store_true")
  parser.add_argument("--quiet", action="store_true", help="no progress bar")
  # dest is not 'procedure': that is the positional apparatus name.
  parser.add_argument("--procedure", dest="design", choices=("sweep", "staircase", "quest"),
                      default="sweep", help="sweep (default): every level, --trials each; "
                      "staircase: the Adolph lab's up-down staircase (protocols.staircase) "
                      "on --levels levels (default 101), at most --trials trials (default 40) "
                      "per controller, one trial at a time (--size, --workers unused); "
                      "quest: QUEST+ (protocols.quest; pip install -e \".[quest]\"), "
                      "the same way")
  return parser


def _os_message(error):
  """An OSError in words, with the path it concerns ('Permission denied: /sys/x')."""
  where = error.filename if error.filename is not None else ""
  return f"{error.strerror or error}" + (f": {where}" if where else "")


def main(argv=None):
  argv = sys.argv[1:] if argv is None else argv
  parser = _parser()
  args = parser.parse_args(argv)
  for flag in ("levels", "trials", "workers"):
    value = getattr(args, flag)
    if value is not None and value < 1:
      parser.error(f"--{flag} must be at least 1")
  if args.seed < 0:
    parser.error("--seed must be at least 0 (0: the study's seeds)")
  names = procedures.NAMES if args.procedure == "all" else (args.procedure,)
  try:
    _main(args, names, argv)
  except (ValueError, ImportError) as error:
    parser.exit(2, f"protocols.run: {error}\n")
  except OSError as error:  # an --out that cannot be made or written: /sys, /proc, a full disk
    parser.exit(2, f"protocols.run: {_os_message(error)}\n")
  except KeyboardInterrupt:
    parser.exit(130, "\nprotocols.run: interrupted; completed trials are saved, "
                "rerun the same command to resume\n")
  return 0


def _main(args, names, argv):
  """Runs, summarises and draws what main's arguments ask for."""
  runner, staircase = run, None
  if args.address is not None and args.executor != "ray":
    raise ValueError("--address goes with --executor ray")
  if args.design in ("staircase", "quest"):
    if args.executor != "local":
      raise ValueError(f"a {args.design} runs one trial at a time, each chosen by the last: "
                       "it has no executor but the local one")
    # Either adaptive module: procedure, run and summary alike.
    # (quest.run refuses with an ImportError, exit 2, if questplus is missing.)
    staircase = importlib.import_module(f"protocols.{args.design}")
    procedure_list = [staircase.procedure(n, args.levels, args.trials) for n in names]
    runner = staircase.run
  else:
    procedure_list = [procedures.get(n, args.size, args.levels, args.trials) for n in names]
  procedure_list = [dataclasses.replace(p, replication_seed=args.seed) for p in procedure_list]
  refs = controller_refs(args.controllers, names)
  extra = dict(executor=args.executor, address=args.address) if runner is run else {}
  rows = runner(procedure_list, refs, args.out, args.workers, args.backend,
                progress=not args.quiet, argv=["protocols.run"] + list(argv), **extra)
  print(summary(rows))
  if staircase is not None:
    print(staircase.summary(procedure_list, refs, args.out))
  if not args.no_figure:
    from protocols import figure  # pylint: disable=import-outside-toplevel
    for path in figure.draw(args.out):
      print(f"figure: {path}")


if __name__ == "__main__":
  sys.exit(main())
