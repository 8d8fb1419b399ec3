"""Batches of dm_env environments, in this process or across worker processes.

A batched environment looks like a dm_env whose time-step fields carry a
leading environment axis and whose observations are already flat float32
vectors. Each environment keeps dm_env's own semantics: after a LAST step,
its next `step` starts a new episode (the action is ignored) and returns
FIRST with reward 0 and discount 1. That one wasted slot per episode is what
lets the policy evaluate the critic on a time limit's final observation with
the episode's own LSTM state, for the truncation bootstrap.

Worker processes are agents.executor's (spawned, one pipe each, stepped in
lockstep); this module imports no JAX so workers stay light. Every
environment is re-seeded at every `reset`, from one run seed
(`environment_seeds`), which makes each iteration of training a pure
function of (seed, iteration) and of the environments' curricula, the one
state they carry from iteration to iteration (`curriculum_states`).
"""

import abc
from typing import Callable, Optional, Sequence

import dm_env
import numpy as np

from agents import executor
from agents.controllers import observations
from agents.training import episode_statistics

EnvironmentFactory = Callable[..., dm_env.Environment]


def environment_seeds(run_seed: int, iteration: int,
                      num_envs: int) -> list[int]:
  """Independent 31-bit seeds for every environment of one iteration."""
  sequence = np.random.SeedSequence([int(run_seed), int(iteration)])
  return [int(s) & 0x7FFFFFFF for s in sequence.generate_state(num_envs)]


class BatchedEnvironment(abc.ABC):
  """N environments stepped together; see the module docstring."""

  num_envs: int
  observation_size: int
  action_size: int

  @abc.abstractmethod
  def reset(self, seeds: Sequence[int]) -> dm_env.TimeStep:
    """Re-seeds every environment and starts a new episode in each."""

  @abc.abstractmethod
  def step(self, actions: np.ndarray) -> dm_env.TimeStep:
    """Steps every environment with its row of `actions` ([N, A])."""

  def pop_statistics(self) -> episode_statistics.EpisodeStatistics:
    """End reasons and reward terms of the steps since the last pop (none here)."""
    return episode_statistics.EpisodeStatistics()

  def close(self) -> None:
    pass

  def __enter__(self):
    return self

  def __exit__(self, *unused):
    self.close()


def _reseed(env, seed: int, factory: EnvironmentFactory):
  """Re-seeds in place where the env can be (its RandomState, or `reseed`); else rebuilds."""
  reseed = getattr(env, 'reseed', None)
  if callable(reseed):
    reseed(seed)
    return env
  random_state = getattr(env, 'random_state', None)
  if isinstance(random_state, np.random.RandomState):
    random_state.seed(seed)
    return env
  close = getattr(env, 'close', None)
  if callable(close):
    close()
  return factory(seed=seed)


def _curriculum_state(env):
  state = getattr(env, 'curriculum_state', None)
  return state() if callable(state) else None


def gather_curricula(workers, blocks_of_workers) -> list:
  """Every environment's curriculum state, in batch order, from executor
  workers that hold contiguous blocks and answer `curriculum_states`."""
  return [state for block in workers.call_all('curriculum_states', [()] * len(blocks_of_workers))
          for state in block]


def scatter_curricula(workers, blocks_of_workers, states) -> None:
  """Hands each worker its block's slice of `states` (batch order)."""
  num_envs = blocks_of_workers[-1][1] if blocks_of_workers else 0
  if len(states) != num_envs:
    raise ValueError(f'{len(states)} curriculum states for {num_envs} environments')
  workers.call_all('restore_curricula', [(states[a:b],) for a, b in blocks_of_workers])


def _stack(timesteps) -> tuple[np.ndarray, ...]:
  step_type = np.array([int(ts.step_type) for ts in timesteps], np.int8)
  reward = np.array(
      [0.0 if ts.reward is None else ts.reward for ts in timesteps],
      np.float32)
  discount = np.array(
      [1.0 if ts.discount is None else ts.discount for ts in timesteps],
      np.float32)
  obs = np.stack([observations.flatten_observation(ts.observation)
                  for ts in timesteps])
  return step_type, reward, discount, obs


def _as_timestep(arrays) -> dm_env.TimeStep:
  step_type, reward, discount, obs = arrays
  return dm_env.TimeStep(step_type=step_type, reward=reward, discount=discount,
                         observation=obs)


class InProcessEnvironments(BatchedEnvironment):
  """Environments stepped one after the other in this process."""

  def __init__(self, factory: EnvironmentFactory, seeds: Sequence[int]):
    self._factory = factory
    self._envs = [factory(seed=int(s)) for s in seeds]
    self.num_envs = len(self._envs)
    self.observation_size = observations.observation_size(
        self._envs[0].observation_spec())
    self.action_size = int(np.prod(self._envs[0].action_spec().shape))
    self._statistics = episode_statistics.EpisodeStatistics()

  def reset_arrays(self, seeds):
    if len(seeds) != self.num_envs:
      raise ValueError(f'{len(seeds)} seeds for {self.num_envs} environments')
    self._envs = [_reseed(env, s, self._factory)
                  for env, s in zip(self._envs, seeds)]
    return _stack([env.reset() for env in self._envs])

  def step_arrays(self, actions):
    actions = np.asarray(actions)
    timesteps = [env.step(a) for env, a in zip(self._envs, actions)]
    for env, timestep in zip(self._envs, timesteps):
      self._statistics.record(env, timestep)
    return _stack(timesteps)

  def pop_statistics(self):
    statistics, self._statistics = self._statistics, episode_statistics.EpisodeStatistics()
    return statistics

  def sizes(self):
    """(observation size, action size): what a worker's driver asks first."""
    return self.observation_size, self.action_size

  def curriculum_states(self):
    """Each environment's difficulty curriculum state (None where it has
    none): what a resumed run puts back to go on exactly."""
    return [_curriculum_state(env) for env in self._envs]

  def restore_curricula(self, states):
    if len(states) != self.num_envs:
      raise ValueError(f'{len(states)} curriculum states for {self.num_envs} environments')
    for env, state in zip(self._envs, states):
      if state is not None:
        env.restore_curriculum(state)

  def reset(self, seeds):
    return _as_timestep(self.reset_arrays(seeds))

  def step(self, actions):
    return _as_timestep(self.step_arrays(actions))

  def close(self):
    for env in self._envs:
      close = getattr(env, 'close', None)
      if callable(close):
        close()
    self._envs = []


def blocks(num_envs: int, num_workers: int) -> list[tuple[int, int]]:
  """Contiguous (start, stop) blocks of a batch, one per worker, none empty."""
  num_workers = max(1, min(num_workers, num_envs))
  bounds = np.linspace(0, num_envs, num_workers + 1).round().astype(int)
  return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]


class ParallelEnvironments(BatchedEnvironment):
  """Environments spread over worker processes, talking through pipes.

  Environment i lives on worker i * num_workers // num_envs (contiguous
  blocks). Each command goes to every worker before any answer is read, so
  the workers step their blocks at the same time.
  """

  def __init__(self, factory: EnvironmentFactory, seeds: Sequence[int],
               num_workers: Optional[int] = None):
    self.num_envs = len(seeds)
    self._blocks = blocks(self.num_envs, num_workers or executor.default_num_workers())
    self._workers = executor.Processes(
        InProcessEnvironments, [(factory, list(seeds[a:b])) for a, b in self._blocks],
        'environment worker')
    self.observation_size, self.action_size = self._workers.call_all(
        'sizes', [()] * len(self._blocks))[0]

  def _concatenate(self, results):
    return tuple(np.concatenate(parts) for parts in zip(*results))

  def reset(self, seeds):
    if len(seeds) != self.num_envs:
      raise ValueError(f'{len(seeds)} seeds for {self.num_envs} environments')
    return _as_timestep(self._concatenate(self._workers.call_all(
        'reset_arrays', [(list(seeds[a:b]),) for a, b in self._blocks])))

  def step(self, actions):
    actions = np.asarray(actions)  # As given: in-process and workers agree.
    return _as_timestep(self._concatenate(self._workers.call_all(
        'step_arrays', [(actions[a:b],) for a, b in self._blocks])))

  def curriculum_states(self):
    return gather_curricula(self._workers, self._blocks)

  def restore_curricula(self, states):
    scatter_curricula(self._workers, self._blocks, states)

  def pop_statistics(self):
    merged = episode_statistics.EpisodeStatistics()
    for statistics in self._workers.call_all('pop_statistics', [()] * len(self._blocks)):
      merged.merge(statistics)
    return merged

  def close(self):
    self._workers.close()


def make_batched_environment(factory: EnvironmentFactory, seeds: Sequence[int],
                             num_workers: Optional[int] = None
                             ) -> BatchedEnvironment:
  """Worker processes if num_workers > 0 (None: one per core), else local."""
  if num_workers == 0:
    return InProcessEnvironments(factory, seeds)
  return ParallelEnvironments(factory, seeds, num_workers)
