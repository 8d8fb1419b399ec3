"""Batched environments: seeding, auto-reset, workers equal to in-process."""

import functools

import numpy as np
import pytest

from agents.training import vector_env
import toy_envs


def test_seeds_are_deterministic_and_distinct():
  a = vector_env.environment_seeds(0, 3, 8)
  assert a == vector_env.environment_seeds(0, 3, 8)
  assert len(set(a)) == 8
  assert a != vector_env.environment_seeds(0, 4, 8)
  assert a != vector_env.environment_seeds(1, 3, 8)


def test_auto_reset_follows_dm_env_semantics():
  envs = vector_env.InProcessEnvironments(
      functools.partial(toy_envs.CueRecall, delay=2), [1, 2])
  ts = envs.reset([1, 2])
  assert ts.first().all() and ts.observation.shape == (2, 2)
  step_types = []
  for _ in range(4):
    ts = envs.step(np.zeros((2, 1)))
    step_types.append(ts.step_type.tolist())
  # Two transitions and a LAST (discount 0), then the auto-reset slot FIRST.
  assert [s[0] for s in step_types] == [1, 1, 2, 0]
  assert ts.reward[0] == 0.0 and ts.discount[0] == 1.0


def run(envs, seeds, steps=60):
  rng = np.random.RandomState(0)
  out = [envs.reset(seeds)]
  for _ in range(steps):
    out.append(envs.step(rng.uniform(-1, 1, size=(len(seeds), 2))))
  return out


def test_reset_reseeds_so_episodes_replay_exactly():
  seeds = vector_env.environment_seeds(0, 0, 3)
  envs = vector_env.InProcessEnvironments(toy_envs.PointMass, [7, 8, 9])
  first, second = run(envs, seeds), run(envs, seeds)
  for a, b in zip(first, second):
    np.testing.assert_array_equal(a.observation, b.observation)


@pytest.mark.slow
def test_worker_processes_match_in_process_environments():
  seeds = vector_env.environment_seeds(5, 1, 3)
  local = run(vector_env.InProcessEnvironments(toy_envs.PointMass, seeds),
              seeds)
  with vector_env.ParallelEnvironments(toy_envs.PointMass, seeds,
                                       num_workers=2) as envs:
    assert envs.observation_size == 4 and envs.action_size == 2
    remote = run(envs, seeds)
  for a, b in zip(local, remote):
    for field in ('step_type', 'reward', 'discount', 'observation'):
      np.testing.assert_array_equal(getattr(a, field), getattr(b, field))


class Broken(toy_envs.PointMass):

  def step(self, action):
    raise RuntimeError('physics exploded')


def test_worker_error_is_raised_with_its_traceback():
  envs = vector_env.ParallelEnvironments(Broken, [0, 1], num_workers=1)
  envs.reset(list(range(envs.num_envs)))
  with pytest.raises(RuntimeError, match='physics exploded'):
    envs.step(np.zeros((2, 2)))
  envs.close()


def _statistics_after(envs, actions):
  envs.reset(list(range(envs.num_envs)))
  for a in actions:
    envs.step(a)
  return envs.pop_statistics().summary()


@pytest.mark.parametrize('workers', [0, 2])
def test_statistics_count_end_reasons_and_average_terms(workers):
  # Env 0 acts -1 (its episodes end "fell"), env 1 acts +1. Seven steps:
  # an episode (3 steps), the auto-reset slot, then 3 steps of a second.
  actions = [np.array([[-1.0], [1.0]])] * 7
  envs = vector_env.make_batched_environment(toy_envs.TaskTelling, [0, 1], workers)
  try:
    summary = _statistics_after(envs, actions)
    assert summary['end_reasons'] == {'fell': 2, 'time_limit': 2}
    # 12 transitions paying step = 1, 2, 3 in turn: mean 2; const: mean 1.
    assert summary['reward_terms'] == pytest.approx({'const': 1.0, 'step': 2.0})
    # Popping empties: the auto-reset slot (no transition), then one step.
    envs.step(actions[0])
    envs.step(actions[0])
    again = envs.pop_statistics().summary()
    assert again['end_reasons'] == {} and again['reward_terms'] == pytest.approx(
        {'const': 1.0, 'step': 1.0})
  finally:
    envs.close()


def test_statistics_of_the_walking_task():
  import cassie_suite  # pylint: disable=g-import-not-at-top
  factory = functools.partial(cassie_suite.load, 'blind', time_limit=0.1)
  envs = vector_env.InProcessEnvironments(factory, [0])
  summary = _statistics_after(envs, [np.zeros((1, 10))] * 5)
  # Standing offsets and zero actions: 5 steps up, ended by the time limit.
  assert summary['end_reasons'] == {'time_limit': 1}
  assert len(summary['reward_terms']) == 14
  assert 0 < sum(summary['reward_terms'].values()) <= 1.0


def test_blocks_split_the_batch_contiguously():
  assert vector_env.blocks(3, 2) == [(0, 2), (2, 3)]
  assert vector_env.blocks(32, 2) == [(0, 16), (16, 32)]
  assert vector_env.blocks(2, 5) == [(0, 1), (1, 2)]  # no idle worker
  assert vector_env.blocks(4, 0) == [(0, 4)]


def test_worker_processes_report_and_restore_each_environments_curriculum():
  def played(envs):
    envs.reset(list(range(3)))
    for _ in range(25):  # episodes of 10 steps: the levels move
      envs.step(np.full((3, 2), 0.3))
    return envs.curriculum_states()

  local = vector_env.InProcessEnvironments(toy_envs.CurriculumPointMass, [0, 1, 2])
  parallel = vector_env.ParallelEnvironments(toy_envs.CurriculumPointMass, [0, 1, 2],
                                             num_workers=2)
  states = played(parallel)
  assert states == played(local) and any(s['level'] > 0 for s in states)
  other = vector_env.ParallelEnvironments(toy_envs.CurriculumPointMass, [5, 6, 7],
                                          num_workers=2)
  other.restore_curricula(states)
  assert other.curriculum_states() == states
  for envs in (parallel, other):
    envs.close()
