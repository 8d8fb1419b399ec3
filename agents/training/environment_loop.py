"""The environment loop: actor and (batched) environment, with the clock on.

Acme's loop, for batched environments: it drives `observe_first`, then
select_action / step / observe / update, and reports where the time went:
the environment, the policy (select_action and observe) and the learner
(update, which for an agent runs the learning step when a rollout is full).
Only episodes that end inside the run count towards returns and lengths;
episodes still running when the run stops are not reported.
"""

import time
from typing import Callable, NamedTuple, Optional, Sequence

import numpy as np

from agents import core
from agents.training import counting
from agents.training import episode_statistics
from agents.training import loggers as loggers_lib
from agents.training import vector_env


class Collection(NamedTuple):
  """What one run of the loop saw, before it is summarised.

  Attributes:
    steps: control steps, all environments together.
    returns, lengths: of the episodes that ended in the run.
    total_seconds: wall time of the run.
    env_seconds, policy_seconds, learner_seconds: where it went.
    statistics: the environments' `EpisodeStatistics` of the run.
  """
  steps: int
  returns: list
  lengths: list
  total_seconds: float
  env_seconds: float
  policy_seconds: float
  learner_seconds: float
  statistics: episode_statistics.EpisodeStatistics


class EnvironmentLoop:
  """Runs an actor in a `BatchedEnvironment` for a number of steps."""

  def __init__(self, environment: vector_env.BatchedEnvironment,
               actor: core.Actor,
               counter: Optional[counting.Counter] = None,
               logger: Optional[loggers_lib.Logger] = None,
               step_callback: Optional[Callable[[int], None]] = None):
    """Creates the loop.

    Args:
      environment: the batch of environments.
      actor: a batched actor (or agent).
      counter: counts 'steps' (control steps of all environments) and
        'episodes'.
      logger: receives one summary row per `run`.
      step_callback: called with the number of control steps done so far in
        this run (all environments), e.g. to advance a progress bar.
    """
    self._environment = environment
    self._actor = actor
    self._counter = counter or counting.Counter()
    self._logger = logger or loggers_lib.NoOpLogger()
    self._step_callback = step_callback

  def run(self, num_steps: int, seeds: Sequence[int]) -> dict:
    """Resets every environment with `seeds` and runs `num_steps` steps each.

    Returns:
      The summary row that was logged: mean episode return and length over
      episodes that ended, their count, steps per second (overall and for
      collection alone), seconds in environment, policy and learner, and,
      where the tasks tell them, `end_reasons` (counts over the episodes
      that ended), `reward_terms` (each term's mean per step) and, on test
      apparatus, `success` (crossings per terrain and difficulty bin:
      `episode_statistics`).
    """
    result = summarize(self.collect(num_steps, seeds), self._counter)
    self._logger.write(result)
    return result

  def collect(self, num_steps: int, seeds: Sequence[int]) -> Collection:
    """What `run` summarises, unsummarised (pieces of a batch add up:
    `merge`), and uncounted."""
    env, actor = self._environment, self._actor
    env_seconds = policy_seconds = learner_seconds = 0.0
    started = time.perf_counter()
    timestep = env.reset(seeds)
    env_seconds += time.perf_counter() - started
    actor.observe_first(timestep)
    episode_return = np.zeros(env.num_envs)
    episode_length = np.zeros(env.num_envs, np.int64)
    returns, lengths = [], []
    for step in range(num_steps):
      t0 = time.perf_counter()
      action = actor.select_action(timestep.observation)
      t1 = time.perf_counter()
      timestep = env.step(action)
      t2 = time.perf_counter()
      actor.observe(action, timestep)
      t3 = time.perf_counter()
      actor.update()
      t4 = time.perf_counter()
      env_seconds += t2 - t1
      policy_seconds += (t1 - t0) + (t3 - t2)
      learner_seconds += t4 - t3

      # An auto-reset slot (FIRST) is no transition: nothing to add.
      moved = ~timestep.first()
      episode_return += np.where(moved, timestep.reward, 0.0)
      episode_length += moved
      for i in np.flatnonzero(timestep.last()):
        returns.append(float(episode_return[i]))
        lengths.append(int(episode_length[i]))
        episode_return[i], episode_length[i] = 0.0, 0
      if self._step_callback is not None:
        self._step_callback((step + 1) * env.num_envs)

    return Collection(steps=num_steps * env.num_envs, returns=returns, lengths=lengths,
                      total_seconds=time.perf_counter() - started,
                      env_seconds=env_seconds, policy_seconds=policy_seconds,
                      learner_seconds=learner_seconds, statistics=env.pop_statistics())


def merge(pieces: Sequence[Collection], total_seconds: float,
          learner_seconds: float = 0.0) -> Collection:
  """One batch's collection from its pieces, collected side by side (each
  on its own environments): steps, episodes and statistics add up; the
  environment and policy seconds are the pieces' mean (they ran at the same
  time); the wall time and the learner's are the caller's."""
  statistics = episode_statistics.EpisodeStatistics()
  for piece in pieces:
    statistics.merge(piece.statistics)
  return Collection(
      steps=sum(p.steps for p in pieces),
      returns=[r for p in pieces for r in p.returns],
      lengths=[n for p in pieces for n in p.lengths],
      total_seconds=total_seconds,
      env_seconds=float(np.mean([p.env_seconds for p in pieces])),
      policy_seconds=float(np.mean([p.policy_seconds for p in pieces])),
      learner_seconds=learner_seconds, statistics=statistics)


def summarize(collection: Collection, counter: counting.Counter) -> dict:
  """The summary row of one run (see `EnvironmentLoop.run`); counts it."""
  c = collection
  statistics = c.statistics.summary()
  counts = counter.increment(steps=c.steps, episodes=len(c.returns))
  return {
      'steps': counts['steps'],
      'episodes': counts['episodes'],
      'episode_return': float(np.mean(c.returns)) if c.returns else float('nan'),
      'episode_length': float(np.mean(c.lengths)) if c.lengths else float('nan'),
      'episodes_ended': len(c.returns),
      'steps_per_second': c.steps / c.total_seconds,
      'collection_steps_per_second': c.steps / max(c.env_seconds + c.policy_seconds, 1e-9),
      'env_seconds': c.env_seconds,
      'policy_seconds': c.policy_seconds,
      'learner_seconds': c.learner_seconds,
      # How the episodes that ended, ended; each reward term's mean per step.
      'end_reasons': statistics['end_reasons'],
      'reward_terms': statistics['reward_terms'],
      'success': statistics['success'],
  }
