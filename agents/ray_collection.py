"""Training collection on Ray: `python -m agents.train ... --executor ray`.

Rollout workers are Ray actors. Each holds a contiguous block of the
batch's environments (the blocks `vector_env.ParallelEnvironments` would
give its processes) and its own copy of the acting step, and collects a
whole rollout of its block per iteration: the learner's variables go out
once per iteration through Ray's object store, and one rollout piece comes
back, instead of a round trip per control step. The learner stays here, one
jitted update on the pieces put side by side.

Every worker draws its rows of the whole batch's exploration noise
(`acting.EnvRows`), so a batch collected on Ray is the batch the local
executor collects for the same seed and iteration, up to float32 rounding
(the networks run on a smaller batch).
"""

import os
import time
from typing import Any, Callable, NamedTuple, Optional, Sequence

import numpy as np

from agents import environment_loop
from agents import ray_runtime
from agents import vector_env


class WorkerSpec(NamedTuple):
  """What a rollout worker builds itself from (all picklable).

  Attributes:
    factory: factory(seed=int) -> dm_env.Environment.
    config: the run's PPOConfig.
    observation_size, action_size: the task's.
    layout: the task's observation layout ({name: size}).
    seed: the run seed.
    mirror_maps: the task's mirror maps, where the learner uses them.
    blind: the frozen base's (path as given, sha256), or None.
  """
  factory: Callable
  config: Any
  observation_size: int
  action_size: int
  layout: dict
  seed: int
  mirror_maps: Any
  blind: Optional[tuple]


class _PushedVariables:
  """A variable source holding what the driver last pushed."""

  def __init__(self):
    self.variables = {}

  def get_variables(self, names):
    return [self.variables[name] for name in names]


class RolloutWorker:
  """A Ray actor: one block of environments and an actor acting in them."""

  def __init__(self, spec: WorkerSpec, rows, seeds, directory: str):
    ray_runtime.single_thread_environment()
    ray_runtime.enter_driver_directory(directory)
    # pylint: disable=import-outside-toplevel
    from agents import composition
    from agents import networks as networks_lib
    from agents.ppo import acting
    config = spec.config
    frozen = None
    if spec.blind is not None:
      path, sha256 = spec.blind
      frozen = composition.load_frozen_base(path, spec.layout, spec.action_size)
      if frozen.sha256 != sha256:
        raise RuntimeError(f'the base {path} on this node has sha256 {frozen.sha256}, '
                           f'the driver\'s {sha256}')
    networks = networks_lib.make_networks(spec.observation_size, spec.action_size, config,
                                          residual=frozen is not None)

    def zero_state(batch_size):  # what the learner's zero_state holds
      state = {'actor': networks.actor_initial_state(batch_size),
               'critic': networks.critic_initial_state(batch_size)}
      if spec.mirror_maps is not None:
        state['mirror'] = networks.actor_initial_state(batch_size)
      return state

    self._source = _PushedVariables()
    self._envs = vector_env.InProcessEnvironments(spec.factory, seeds)
    self._rows = acting.EnvRows(*rows)
    self._source.variables = {'params': None, 'normalizer': None, 'iteration': 0}
    self._actor_args = (networks, config, self._source, zero_state,
                        self._envs.num_envs, spec.seed, spec.mirror_maps, frozen)
    self._actor = None
    self._length = config.rollout_length

  def collect(self, variables: dict, seeds: Sequence[int]):
    """One rollout of this block: (Rollout, environment_loop.Collection)."""
    from agents.ppo import acting  # pylint: disable=import-outside-toplevel
    self._source.variables = variables
    if self._actor is None:  # it pulls variables as it is built
      self._actor = acting.RolloutActor(*self._actor_args, env_rows=self._rows)
    self._actor.update()
    loop = environment_loop.EnvironmentLoop(self._envs, self._actor)
    collection = loop.collect(self._length, seeds)
    return self._actor.take_rollout(), collection

  def close(self):
    self._envs.close()


def concatenate(pieces):
  """The batch's rollout from its blocks' rollouts, in block order."""
  import jax  # pylint: disable=import-outside-toplevel
  first = pieces[0]
  fields = {name: np.concatenate([getattr(p, name) for p in pieces], axis=1)
            for name in first._fields if name != 'chunk_states'}
  states = None
  if first.chunk_states is not None:
    states = jax.tree.map(lambda *leaves: np.concatenate(leaves, axis=1),
                          *[p.chunk_states for p in pieces])
  return type(first)(chunk_states=states, **fields)


class RayEnvironmentLoop:
  """The environment loop of a PPO agent, collected on Ray workers.

  `run(num_steps, seeds)` has `environment_loop.EnvironmentLoop.run`'s
  contract for an agent: it collects one rollout of `num_steps` (the
  config's rollout length) in every environment, runs the learner on it
  (the agent's `last_metrics`) and returns the same summary row.
  """

  def __init__(self, agent, spec: WorkerSpec, seeds: Sequence[int],
               num_workers: Optional[int] = None, address: Optional[str] = None):
    ray = ray_runtime.connect(address, num_cpus=num_workers if address is None else None)
    self._ray = ray
    self._agent = agent
    num_envs = len(seeds)
    num_workers = min(num_workers or ray_runtime.cluster_cpus(), num_envs)
    bounds = np.linspace(0, num_envs, num_workers + 1).round().astype(int)
    self._blocks = list(zip(bounds[:-1], bounds[1:]))
    self._length = spec.config.rollout_length
    worker_class = ray.remote(num_cpus=1, max_restarts=0)(RolloutWorker)
    directory = os.getcwd()
    self._workers = [worker_class.remote(spec, (int(a), int(b), num_envs),
                                         list(seeds[a:b]), directory)
                     for a, b in self._blocks]
    from agents import counting  # pylint: disable=import-outside-toplevel
    self._counter = counting.Counter()

  def collect(self, seeds: Sequence[int]):
    """One iteration's rollout of the whole batch, and its Collection."""
    started = time.perf_counter()
    names = ('params', 'normalizer', 'iteration')
    values = self._agent.learner.get_variables(list(names))
    variables = self._ray.put(dict(zip(names, values)))
    refs = [worker.collect.remote(variables, list(seeds[a:b]))
            for worker, (a, b) in zip(self._workers, self._blocks)]
    try:
      pieces = self._ray.get(refs)
    except self._ray.exceptions.RayError as error:
      raise RuntimeError(f'a rollout worker failed: {error}') from None
    rollout = concatenate([rollout for rollout, _ in pieces])
    return rollout, [collection for _, collection in pieces], time.perf_counter() - started

  def run(self, num_steps: int, seeds: Sequence[int]) -> dict:
    if num_steps != self._length:
      raise ValueError(f'Ray workers collect whole rollouts of {self._length} steps, '
                       f'not {num_steps}')
    started = time.perf_counter()
    rollout, pieces, _ = self.collect(seeds)
    learner_started = time.perf_counter()
    self._agent.last_metrics = self._agent.learner.step(rollout)
    learner_seconds = time.perf_counter() - learner_started
    collection = environment_loop.merge(pieces, time.perf_counter() - started,
                                        learner_seconds)
    return environment_loop.summarize(collection, self._counter)

  def close(self):
    for worker in self._workers:
      self._ray.kill(worker)
    self._workers = []
