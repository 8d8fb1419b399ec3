"""Batches of dm_env environments, in this process or across worker processes.

A batched environment looks like a dm_env whose time-step fields carry a
leading environment axis and whose observations are already flat float32
vectors. Each environment keeps dm_env's own semantics: after a LAST step,
its next `step` starts a new episode (the action is ignored) and returns
FIRST with reward 0 and discount 1. That one wasted slot per episode is what
lets the policy evaluate the critic on a time limit's final observation with
the episode's own LSTM state, for the truncation bootstrap.

Worker processes are started with 'spawn' (forking a process that runs JAX
is unsafe) and talk to the learner through pipes; this module imports no JAX
so workers stay light. Every environment is re-seeded at every `reset`, from
one run seed (`environment_seeds`), which makes each iteration of training a
pure function of (seed, iteration).
"""

import abc
import multiprocessing
import os
import traceback
from typing import Callable, Optional, Sequence

import dm_env
import numpy as np

from agents.training import episode_statistics
from agents.controllers import observations

EnvironmentFactory = Callable[..., dm_env.Environment]


def environment_seeds(run_seed: int, iteration: int,
                      num_envs: int) -> list[int]:
  """Independent 31-bit seeds for every environment of one iteration."""
  sequence = np.random.SeedSequence([int(run_seed), int(iteration)])
  return [int(s) & 0x7FFFFFFF for s in sequence.generate_state(num_envs)]


def default_num_workers() -> int:
  """One worker per core this process may use."""
  try:
    return len(os.sched_getaffinity(0))
  except AttributeError:  # Not Linux.
    return os.cpu_count() or 1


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


def _worker(connection, factory, seeds):
  """Worker process: owns some environments and answers commands."""
  os.environ.setdefault('OMP_NUM_THREADS', '1')
  try:
    envs = InProcessEnvironments(factory, seeds)
    connection.send(('ok', (envs.observation_size, envs.action_size)))
    while True:
      command, payload = connection.recv()
      if command == 'step':
        connection.send(('ok', envs.step_arrays(payload)))
      elif command == 'reset':
        connection.send(('ok', envs.reset_arrays(payload)))
      elif command == 'statistics':
        connection.send(('ok', envs.pop_statistics()))
      elif command == 'close':
        envs.close()
        connection.send(('ok', None))
        return
      else:
        raise ValueError(f'unknown command {command!r}')
  except (KeyboardInterrupt, EOFError):
    return
  except Exception:  # pylint: disable=broad-except
    # Everything goes back to the learner, which raises it with context.
    try:
      connection.send(('error', traceback.format_exc()))
    except (BrokenPipeError, EOFError):
      pass


def blocks(num_envs: int, num_workers: int) -> list[tuple[int, int]]:
  """Contiguous (start, stop) blocks of a batch, one per worker, none empty."""
  num_workers = max(1, min(num_workers, num_envs))
  bounds = np.linspace(0, num_envs, num_workers + 1).round().astype(int)
  return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]


class WorkerProcesses:
  """Spawned worker processes, one pipe each, answering ('ok'|'error', x).

  `target(connection, *args)` runs in each (spawned: forking a process that
  runs JAX is unsafe), answers once when it is ready and then once per
  command, and returns on ('close', None). A worker that dies or fails is
  named (`name` and its index) in the RuntimeError, and all are closed.
  """

  def __init__(self, target: Callable, args_per_worker: Sequence[tuple], name: str):
    self._name = name
    context = multiprocessing.get_context('spawn')
    self._connections, self._processes = [], []
    for args in args_per_worker:
      parent, child = context.Pipe()
      process = context.Process(target=target, args=(child,) + tuple(args), daemon=True)
      process.start()
      child.close()
      self._connections.append(parent)
      self._processes.append(process)

  def send_all(self, messages) -> None:
    """One (command, payload) per worker, all sent before any answer is read."""
    for connection, message in zip(self._connections, messages):
      connection.send(message)

  def receive_all(self) -> list:
    results = []
    for index, connection in enumerate(self._connections):
      try:
        status, payload = connection.recv()
      except EOFError as error:
        code = self._processes[index].exitcode
        self.close()
        raise RuntimeError(f'{self._name} {index} died (exit code {code})') from error
      if status == 'error':
        self.close()
        raise RuntimeError(f'{self._name} {index} failed:\n{payload}')
      results.append(payload)
    return results

  def close(self) -> None:
    for connection in self._connections:
      try:
        connection.send(('close', None))
      except (BrokenPipeError, OSError):
        pass
    for connection, process in zip(self._connections, self._processes):
      try:
        if connection.poll(5):
          connection.recv()
      except (EOFError, OSError):
        pass
      process.join(timeout=5)
      if process.is_alive():
        process.terminate()
        process.join(timeout=5)
      connection.close()
    self._connections, self._processes = [], []


class ParallelEnvironments(BatchedEnvironment):
  """Environments spread over worker processes, talking through pipes.

  Environment i lives on worker i * num_workers // num_envs (contiguous
  blocks). Each command goes to every worker before any answer is read, so
  the workers step their blocks at the same time.
  """

  def __init__(self, factory: EnvironmentFactory, seeds: Sequence[int],
               num_workers: Optional[int] = None):
    self.num_envs = len(seeds)
    self._blocks = blocks(self.num_envs, num_workers or default_num_workers())
    self._workers = WorkerProcesses(
        _worker, [(factory, list(seeds[a:b])) for a, b in self._blocks],
        'environment worker')
    specs = self._workers.receive_all()
    self.observation_size, self.action_size = specs[0]

  def _concatenate(self, results):
    return tuple(np.concatenate(parts) for parts in zip(*results))

  def reset(self, seeds):
    if len(seeds) != self.num_envs:
      raise ValueError(f'{len(seeds)} seeds for {self.num_envs} environments')
    self._workers.send_all([('reset', list(seeds[a:b])) for a, b in self._blocks])
    return _as_timestep(self._concatenate(self._workers.receive_all()))

  def step(self, actions):
    actions = np.asarray(actions)  # As given: in-process and workers agree.
    self._workers.send_all([('step', actions[a:b]) for a, b in self._blocks])
    return _as_timestep(self._concatenate(self._workers.receive_all()))

  def pop_statistics(self):
    self._workers.send_all([('statistics', None)] * len(self._blocks))
    merged = episode_statistics.EpisodeStatistics()
    for statistics in self._workers.receive_all():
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
