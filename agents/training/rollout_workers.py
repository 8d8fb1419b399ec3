"""Rollout workers: each collects whole rollouts of its block of the batch.

A rollout worker holds a contiguous block of the batch's environments (the
blocks `vector_env.ParallelEnvironments` gives its processes) and its own
copy of the acting step, and collects a whole rollout of its block per
iteration: the learner's variables go out once per iteration and one
rollout piece comes back, instead of a round trip per control step. The
learner stays in the driver, one jitted update on the pieces put side by
side (`WorkerLoop`). The workers run on agents.executor (`RolloutPool`):
local processes (the local executor of `agents.train`) or Ray actors
(`--executor ray`, on one machine or a cluster: docs/cluster.md).

Every worker draws its rows of the whole batch's exploration noise
(`acting.EnvRows`), so a batch collected in blocks is the batch one actor
collects on the whole batch in one process for the same seed and
iteration, up to float32 rounding (the networks run on smaller batches).
A given number of workers gives the same result every time.

This module imports no JAX: spawned workers import it first and set their
threads before JAX comes in.
"""

import os
import time
from typing import Any, Callable, NamedTuple, Optional, Sequence

import numpy as np

from agents import executor
from agents import ray_runtime
from agents.training import environment_loop
from agents.training import vector_env


class WorkerSpec(NamedTuple):
  """What a rollout worker builds itself from (all picklable).

  Attributes:
    factory: factory(seed=int) -> dm_env.Environment.
    config: the run's PPOConfig.
    observation_size, action_size: the task's.
    privileged_size: values after the observation that only the critic reads.
    layout: the task's observation layout ({name: size}).
    seed: the run seed.
    mirror_maps: the task's mirror maps, where the learner uses them.
    blind: the frozen base's (path as given, sha256), or None.
    command_offset: the residual's command offset (`CommandOffset.to_dict`),
      or None.
  """
  factory: Callable
  config: Any
  observation_size: int
  action_size: int
  layout: dict
  seed: int
  mirror_maps: Any
  blind: Optional[tuple]
  command_offset: Optional[dict] = None
  privileged_size: int = 0


class _PushedVariables:
  """A variable source holding what the driver last pushed."""

  def __init__(self):
    self.variables = {}

  def get_variables(self, names):
    return [self.variables[name] for name in names]


class RolloutWorker:
  """One block of environments and an actor acting in them (a worker of
  `RolloutPool`: a local process or a Ray actor)."""

  def __init__(self, spec: WorkerSpec, rows, seeds, directory: str):
    ray_runtime.single_thread_environment()
    ray_runtime.enter_driver_directory(directory)
    # pylint: disable=import-outside-toplevel
    from agents.controllers import composition
    from agents.ppo import networks as networks_lib
    from agents.controllers import residual
    from agents.ppo import acting
    config = spec.config
    frozen = None
    action_size = spec.action_size
    if spec.blind is not None:
      path, sha256 = spec.blind
      frozen = composition.load_frozen_base(
          path, spec.layout, spec.action_size,
          residual.CommandOffset.from_dict(spec.command_offset))
      action_size = frozen.residual_action_size
      if frozen.sha256 != sha256:
        raise RuntimeError(f'the base {path} on this node has sha256 {frozen.sha256}, '
                           f'the driver\'s {sha256}')
    networks = networks_lib.make_networks(spec.observation_size, action_size, config,
                                          residual=frozen is not None,
                                          privileged_size=spec.privileged_size)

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

  def curriculum_states(self):
    return self._envs.curriculum_states()

  def restore_curricula(self, states):
    self._envs.restore_curricula(states)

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


class RolloutPool:
  """Rollout workers on agents.executor: local processes (`executor` 'local')
  or Ray actors ('ray', on a local Ray or the cluster at `address`)."""

  def __init__(self, spec: WorkerSpec, seeds: Sequence[int], num_workers: Optional[int] = None,
               executor_name: str = 'local', address: Optional[str] = None):
    count = num_workers or executor.default_num_workers()
    if executor_name == 'ray':
      ray_runtime.connect(address, num_cpus=num_workers if address is None else None)
      count = num_workers or ray_runtime.cluster_cpus()
    self.blocks = vector_env.blocks(len(seeds), count)
    directory = os.getcwd()
    self._workers = executor.start(
        RolloutWorker,
        [(spec, (a, b, len(seeds)), list(seeds[a:b]), directory) for a, b in self.blocks],
        'rollout worker', executor_name, address)

  def collect(self, variables, seeds_per_block):
    """Every block's (Rollout, Collection); the variables go to each worker once."""
    return self._workers.call_all('collect', [(seeds,) for seeds in seeds_per_block],
                                  shared=(variables,))

  def curriculum_states(self):
    """Every environment's curriculum state, in batch order."""
    return vector_env.gather_curricula(self._workers, self.blocks)

  def restore_curricula(self, states):
    vector_env.scatter_curricula(self._workers, self.blocks, states)

  def close(self):
    self._workers.close()


class WorkerLoop:
  """The environment loop of a PPO agent whose rollouts workers collect.

  `run(num_steps, seeds)` has `environment_loop.EnvironmentLoop.run`'s
  contract for an agent: it collects one rollout of `num_steps` (the
  config's rollout length) in every environment, runs the learner on it
  (the agent's `last_metrics`) and returns the same summary row. `pool` is
  a `RolloutPool`; the loop closes it.
  """

  def __init__(self, agent, pool, rollout_length: int):
    from agents.training import counting  # pylint: disable=import-outside-toplevel
    self._agent, self._pool, self._length = agent, pool, rollout_length
    self._counter = counting.Counter()

  def collect(self, seeds: Sequence[int]):
    """One iteration's rollout of the whole batch, and its blocks' Collections."""
    import jax  # pylint: disable=import-outside-toplevel
    params, normalizer, iteration = self._agent.learner.get_variables(
        ['params', 'normalizer', 'iteration'])
    variables = {'params': jax.tree.map(np.asarray, params),
                 'normalizer': jax.tree.map(np.asarray, normalizer),
                 'iteration': int(iteration)}
    pieces = self._pool.collect(variables, [list(seeds[a:b]) for a, b in self._pool.blocks])
    return (concatenate([rollout for rollout, _ in pieces]),
            [collection for _, collection in pieces])

  def run(self, num_steps: int, seeds: Sequence[int]) -> dict:
    if num_steps != self._length:
      raise ValueError(f'rollout workers collect whole rollouts of {self._length} steps, '
                       f'not {num_steps}')
    started = time.perf_counter()
    rollout, pieces = self.collect(seeds)
    learner_started = time.perf_counter()
    self._agent.last_metrics = self._agent.learner.step(rollout)
    learner_seconds = time.perf_counter() - learner_started
    collection = environment_loop.merge(pieces, time.perf_counter() - started,
                                        learner_seconds)
    return environment_loop.summarize(collection, self._counter)

  def close(self):
    self._pool.close()
