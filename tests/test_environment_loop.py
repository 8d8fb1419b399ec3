"""The environment loop's bookkeeping, with a fake actor."""

import functools

import numpy as np

from agents import core
from agents.training import counting
from agents.training import environment_loop
from agents.training import loggers
from agents.training import vector_env
import toy_envs


class FakeActor(core.Actor):
  """Always answers 1.0 and counts the calls it receives."""

  def __init__(self):
    self.calls = {'observe_first': 0, 'select_action': 0, 'observe': 0,
                  'update': 0}

  def observe_first(self, timestep):
    self.calls['observe_first'] += 1
    assert timestep.first().all()

  def select_action(self, observation):
    self.calls['select_action'] += 1
    return np.ones((observation.shape[0], 1))

  def observe(self, action, next_timestep):
    self.calls['observe'] += 1

  def update(self, wait=False):
    self.calls['update'] += 1


class ListLogger(loggers.Logger):

  def __init__(self):
    self.rows = []

  def write(self, values):
    self.rows.append(dict(values))


def test_loop_counts_finished_episodes_and_times_everything():
  envs = vector_env.InProcessEnvironments(
      functools.partial(toy_envs.CueRecall, delay=2), [0, 1])
  actor, logger, counter = FakeActor(), ListLogger(), counting.Counter()
  loop = environment_loop.EnvironmentLoop(envs, actor, counter, logger)
  result = loop.run(num_steps=10, seeds=[3, 4])
  # Per env: an episode is 3 steps, then one auto-reset slot; 10 steps end 2.
  assert result['episodes_ended'] == 4
  assert result['episode_length'] == 3.0
  # The mean of four returns of +-1.
  assert result['episode_return'] in (-1.0, -0.5, 0.0, 0.5, 1.0)
  assert actor.calls == {'observe_first': 1, 'select_action': 10, 'observe': 10,
                         'update': 10}
  assert counter.get_counts() == {'steps': 20, 'episodes': 4}
  for key in ('steps_per_second', 'env_seconds', 'policy_seconds',
              'learner_seconds'):
    assert result[key] >= 0.0
  assert logger.rows == [result]


def test_loop_reports_no_episode_when_none_ended():
  envs = vector_env.InProcessEnvironments(toy_envs.PointMass, [0])
  result = environment_loop.EnvironmentLoop(envs, FakeActor()).run(5, seeds=[0])
  assert result['episodes_ended'] == 0 and np.isnan(result['episode_return'])


def test_loop_reports_how_episodes_ended_and_what_terms_paid():
  envs = vector_env.InProcessEnvironments(toy_envs.TaskTelling, [0, 1])
  result = environment_loop.EnvironmentLoop(envs, FakeActor()).run(4, seeds=[0, 1])
  # FakeActor acts +1: both episodes end by the time limit after 3 steps.
  assert result['episodes_ended'] == 2
  assert result['end_reasons'] == {'time_limit': 2}
  assert result['reward_terms'] == {'const': 1.0, 'step': 2.0}
  # The plain toy environments tell nothing: empty, not missing.
  plain = environment_loop.EnvironmentLoop(
      vector_env.InProcessEnvironments(toy_envs.PointMass, [0]), FakeActor()).run(3, seeds=[0])
  assert plain['end_reasons'] == {} and plain['reward_terms'] == {}
