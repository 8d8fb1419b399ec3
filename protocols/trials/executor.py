"""Running chunks of trials (one controller at one level): in this process, in
local worker processes, or on Ray actors (the Ray half below). A worker keeps
its compiled scenes, one per controller interface for the world's.
"""
import collections
import dataclasses
import json
import multiprocessing
import os
import queue
import traceback
from typing import Optional, Tuple

import agents
from agents import ray_runtime
from protocols.trials import controllers as controllers_lib
from protocols.trials import manifest as manifest_lib
from protocols.trials import procedures, trial

DEFAULT_BACKEND = "protocols.trials.trial:make_world_scene"
# Backends as manifests written before protocols/ had rooms name them (split
# strings, so that renaming tools leave the old names alone).
MOVED_BACKENDS = {
    "protocols" + ".trial:make_world_scene": DEFAULT_BACKEND,
    "protocols" + ".fake_world:make_scene": "protocols.trials.fake_world:make_scene",
    "protocols" + ".fake_world:make_slow_scene": "protocols.trials.fake_world:make_slow_scene",
}


def scene_factory(backend):
  """The scene factory named by `backend` (module:function; an old name as
  MOVED_BACKENDS maps it)."""
  return agents.import_entry(MOVED_BACKENDS.get(backend, backend))


@dataclasses.dataclass(frozen=True)
class Chunk:
  """Trials of one controller at one level, run in one scene."""
  procedure: procedures.Procedure
  controller: controllers_lib.ControllerRef
  level_index: int
  trial_indices: Tuple[int, ...]


# --- Running chunks. -----------------------------------------------------------

class Worker:
  """Runs chunks; keeps its controllers and its scenes.

  A scene that `serves_every_level` (the world's) is kept per task
  interface, so that a worker alternating between controllers compiles
  each interface once; any other scene is kept for its level only.
  """

  # Scenes kept at once: a run's controllers rarely have more interfaces.
  MAX_SCENES = 4

  def __init__(self, backend):
    self._make_scene = scene_factory(backend)
    self._controllers = {}
    self._scenes = collections.OrderedDict()  # key -> scene, oldest first

  def _scene(self, chunk, task, options):
    key = (manifest_lib.procedure_key(chunk.procedure), task,
           json.dumps(options, sort_keys=True))
    scene = self._scenes.get(key) or self._scenes.get(key + (chunk.level_index,))
    if scene is None:
      while len(self._scenes) >= self.MAX_SCENES:
        self._scenes.popitem(last=False)  # free the oldest model before the next compile
      # Options only when there are some: a backend may take three arguments.
      scene = self._make_scene(chunk.procedure, chunk.level_index, task,
                               *([options] if options else []))
      if not getattr(scene, "serves_every_level", False):
        key += (chunk.level_index,)
      self._scenes[key] = scene
    return scene

  def run(self, chunk):
    ref = chunk.controller
    if ref.name not in self._controllers:
      self._controllers[ref.name] = controllers_lib.load(ref)
    controller = self._controllers[ref.name]
    scene = self._scene(chunk, controllers_lib.task_name(controller),
                        controllers_lib.task_options(controller))
    for trial_index in chunk.trial_indices:
      spec = chunk.procedure.trial(chunk.level_index, trial_index)
      yield trial.run_trial(scene, controller, spec, chunk.procedure, ref.name)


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
    worker = Worker(backend)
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
    worker = Worker(backend)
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




# --- On Ray. ----------------------------------------------------------------------
#
# Trials on Ray: `python -m protocols.run ... --executor ray [--address A]`.
#
# The same chunks as the local executor (one controller at one level), each
# given to one Ray actor that keeps its controllers and its last scene, as a
# local worker process does. Every trial of a chunk is its own call on that
# actor, all submitted at once (an actor runs its calls in order, so the
# scene is still compiled once per chunk), and each result comes back to the
# driver as soon as it is done, where `protocols.run` records it. An actor
# that dies (its process killed, its node lost) takes only its trials not yet
# returned: those go back to the queue as a new chunk for a fresh actor, so a
# lost worker costs no trial and duplicates none. A trial that raises stops
# the run, as it does locally.

# A chunk whose actor died this many times is not retried again: a trial
# that kills every worker it meets would otherwise loop for ever.
MAX_ATTEMPTS = 3


class _TrialActor:
  """A Ray actor around one Worker."""

  def __init__(self, backend, directory):
    ray_runtime.single_thread_environment()
    ray_runtime.enter_driver_directory(directory)
    self._worker = Worker(backend)

  def run_trial(self, chunk):
    """The one trial of `chunk` (a Chunk with one trial index)."""
    (result,) = list(self._worker.run(chunk))
    return result


def execute_on_ray(chunks, backend, workers: Optional[int] = None, address: Optional[str] = None):
  """Yields trial.TrialResult's as they complete, from Ray actors.

  Args:
    chunks: sweep.plan's chunks.
    backend: the scene factory, module:function.
    workers: actors at once (default: the cluster's CPUs).
    address: None starts a local Ray sized to `workers`; 'auto' or
      HOST:PORT joins a cluster.
  """
  if not chunks:
    return
  ray = ray_runtime.connect(address, num_cpus=workers if address is None else None)
  workers = min(workers or ray_runtime.cluster_cpus(), len(chunks))
  actor_class = ray.remote(num_cpus=1, max_restarts=0)(_TrialActor)
  directory = os.getcwd()
  queue = collections.deque((chunk, 1) for chunk in chunks)
  pending = {}  # object ref -> (actor, chunk, trial index, attempt)
  busy = collections.Counter()  # actor -> calls pending on it
  idle = []

  def assign(actor):
    chunk, attempt = queue.popleft()
    for index in chunk.trial_indices:
      one = dataclasses.replace(chunk, trial_indices=(index,))
      pending[actor.run_trial.remote(one)] = (actor, chunk, index, attempt)
      busy[actor] += 1

  try:
    while queue and len(busy) < workers:
      assign(idle.pop() if idle else actor_class.remote(backend, directory))
    while pending:
      (ref,), _ = ray.wait(list(pending), num_returns=1)
      actor, chunk, index, attempt = pending.pop(ref)
      try:
        result = ray.get(ref)
      except ray.exceptions.RayActorError:
        # Every call still pending on this actor fails the same way: take
        # them back now, as one chunk for a fresh actor.
        refs = [r for r, entry in pending.items() if entry[0] is actor]
        lost = [index] + [pending.pop(r)[2] for r in refs]
        del busy[actor]
        if attempt >= MAX_ATTEMPTS:
          raise RuntimeError(
              f"trials {sorted(lost)} of {chunk.controller.name} at level "
              f"{chunk.level_index} of {chunk.procedure.name}: their worker died "
              f"{attempt} times") from None
        queue.appendleft((dataclasses.replace(chunk, trial_indices=tuple(sorted(lost))),
                          attempt + 1))
        assign(actor_class.remote(backend, directory))
        continue
      except ray.exceptions.RayTaskError as error:
        raise RuntimeError(f"a trial worker failed:\n{error}") from None
      busy[actor] -= 1
      if not busy[actor]:
        del busy[actor]
        if queue:
          assign(actor)
        else:
          idle.append(actor)
      yield result
  finally:
    for actor in list(busy) + idle:
      ray.kill(actor)
