"""Running chunks of trials (one controller at one level): in this process, or
on agents.executor's local worker processes or Ray actors. A worker keeps its
controllers and its compiled scenes, one per controller interface for the world's.
"""
import collections
import dataclasses
import json
from typing import Optional, Tuple

import agents
from agents import executor, ray_runtime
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

  def controller(self, ref):
    """The controller of ControllerRef `ref`, built once."""
    if ref.name not in self._controllers:
      self._controllers[ref.name] = controllers_lib.load(ref)
    return self._controllers[ref.name]

  def scene(self, procedure, level_index, controller):
    """A scene of `procedure` at `level_index` for `controller`'s interface."""
    task = controllers_lib.task_name(controller)
    options = controllers_lib.task_options(controller)
    key = (manifest_lib.procedure_key(procedure), task, json.dumps(options, sort_keys=True))
    scene = self._scenes.get(key)
    if scene is None:
      scene = self._scenes.get(key + (level_index,))
    if scene is None:
      while len(self._scenes) >= self.MAX_SCENES:
        self._scenes.popitem(last=False)  # free the oldest model before the next compile
      # Options only when there are some: a backend may take three arguments.
      scene = self._make_scene(procedure, level_index, task, *([options] if options else []))
      if not getattr(scene, "serves_every_level", False):
        key += (level_index,)
      self._scenes[key] = scene
    return scene

  def run_one(self, chunk):
    """The result of `chunk`'s one trial (a chunk of one trial index)."""
    (result,) = list(self.run(chunk))
    return result

  def run(self, chunk):
    controller = self.controller(chunk.controller)
    scene = self.scene(chunk.procedure, chunk.level_index, controller)
    for trial_index in chunk.trial_indices:
      spec = chunk.procedure.trial(chunk.level_index, trial_index)
      yield trial.run_trial(scene, controller, spec, chunk.procedure, chunk.controller.name)


# --- Running chunks on agents.executor. ------------------------------------------
#
# A chunk's trials are one group: one worker runs them in order (so its
# scene serves them all) and each result comes back as soon as it is done,
# where protocols.run records it. Locally a dead worker stops the run; on Ray
# a dead actor's trials not yet returned go back to the queue for a fresh
# actor (agents.executor.MAX_ATTEMPTS at most), so a lost worker costs no
# trial and duplicates none. A trial that raises stops the run either way.

# Bad input a worker meets (a controller that cannot be built): its message,
# as the runner's own process would give it, not a worker's traceback.
REFUSED = (ValueError, ImportError)


def _groups(chunks):
  """Each chunk as a group of one-trial calls of Worker.run_one."""
  return [[(dataclasses.replace(chunk, trial_indices=(index,)),) for index in chunk.trial_indices]
          for chunk in chunks]


def _lost(calls):
  (first,) = calls[0]
  trials = sorted(chunk.trial_indices[0] for (chunk,) in calls)
  return (f"trials {trials} of {first.controller.name} at level {first.level_index} "
          f"of {first.procedure.name}")


def execute(chunks, backend, workers):
  """Yields trial.TrialResult's as they complete, from `workers` processes."""
  if workers <= 1 or len(chunks) <= 1:
    worker = Worker(backend)
    for chunk in chunks:
      yield from worker.run(chunk)
    return
  pool = executor.Processes(Worker, [(backend,)] * min(workers, len(chunks)),
                            "trial worker", refuse=REFUSED)
  try:
    yield from pool.stream("run_one", _groups(chunks))
  finally:
    pool.close()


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
  ray_runtime.connect(address, num_cpus=workers if address is None else None)
  count = min(workers or ray_runtime.cluster_cpus(), len(chunks))
  actors = executor.RayActors(Worker, [(backend,)] * count, "trial worker", address)
  try:
    yield from actors.stream("run_one", _groups(chunks), describe=_lost)
  finally:
    actors.close()
