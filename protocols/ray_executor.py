"""Trials on Ray: `python -m protocols.run ... --executor ray [--address A]`.

The same chunks as the local executor (one controller at one level), each
given to one Ray actor that keeps its controllers and its last scene, as a
local worker process does. Every trial of a chunk is its own call on that
actor, all submitted at once (an actor runs its calls in order, so the
scene is still compiled once per chunk), and each result comes back to the
driver as soon as it is done, where `protocols.run` records it. An actor
that dies (its process killed, its node lost) takes only its trials not yet
returned: those go back to the queue as a new chunk for a fresh actor, so a
lost worker costs no trial and duplicates none. A trial that raises stops
the run, as it does locally.
"""
import collections
import dataclasses
import os
from typing import Optional

from agents import ray_runtime

# A chunk whose actor died this many times is not retried again: a trial
# that kills every worker it meets would otherwise loop for ever.
MAX_ATTEMPTS = 3


class _TrialActor:
  """A Ray actor around one protocols.run worker."""

  def __init__(self, backend, directory):
    ray_runtime.single_thread_environment()
    ray_runtime.enter_driver_directory(directory)
    from protocols import run  # pylint: disable=import-outside-toplevel
    self._worker = run._Worker(backend)  # pylint: disable=protected-access

  def run_trial(self, chunk):
    """The one trial of `chunk` (a run.Chunk with one trial index)."""
    (result,) = list(self._worker.run(chunk))
    return result


def execute(chunks, backend, workers: Optional[int] = None, address: Optional[str] = None):
  """Yields trial.TrialResult's as they complete, from Ray actors.

  Args:
    chunks: run.plan's chunks.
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
