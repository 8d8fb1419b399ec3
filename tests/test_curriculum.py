"""The per-environment difficulty curriculum and episodes that end after a crossing."""
import numpy as np
import pytest

import cassie_suite
from cassie_suite.tasks import curriculum


def test_level_rises_on_a_clean_crossing_falls_on_a_fall_and_holds_on_a_timeout():
  c = curriculum.DifficultyCurriculum(start=0.5, step=0.1, jitter=0.0)
  rs = np.random.RandomState(0)
  assert c(rs) == 0.5
  c.record(crossed=True, fell=False, random_state=rs)
  assert c.level == pytest.approx(0.6)
  c.record(crossed=True, fell=True, random_state=rs)  # crossed, then fell: not mastered
  assert c.level == pytest.approx(0.5)
  c.record(crossed=False, fell=False, random_state=rs)  # ran out of time
  assert c.level == pytest.approx(0.5)
  for _ in range(10):
    c.record(crossed=False, fell=True, random_state=rs)
  assert c.level == 0.0  # never below low


def test_the_top_sends_a_crosser_to_a_random_level_and_jitter_stays_in_range():
  c = curriculum.DifficultyCurriculum(start=0.9, step=0.1, jitter=0.2, low=0.2, high=1.0)
  rs = np.random.RandomState(1)
  c.record(True, False, rs)
  assert c.level == pytest.approx(1.0)
  draws = [c(rs) for _ in range(200)]
  assert 0.8 <= min(draws) and max(draws) == 1.0  # clipped at high
  c.record(True, False, rs)
  assert 0.2 <= c.level < 1.0


@pytest.mark.parametrize("spec, match", [
    ({"start": 0.5, "speed": 1}, "unknown curriculum"),
    ({"start": 1.5}, "difficulty"),
    ({"step": 0.0}, "step"),
    ({"start": 0.1, "low": 0.3}, "low <= start"),
    ({"jitter": "x"}, "curriculum"),
])
def test_bad_curricula_are_refused(spec, match):
  with pytest.raises(ValueError, match=match):
    cassie_suite.load("visual_single_slopes", difficulty=spec)


def test_a_curriculum_moves_each_environment_with_its_own_episodes_reproducibly():
  def levels(seed):
    env = cassie_suite.load("visual_single_slopes", terrain="slope", seed=seed,
                            difficulty={"start": 0.5, "step": 0.1, "jitter": 0.05})
    drawn = []
    for _ in range(3):
      env.reset()
      drawn.append(env.task.difficulty)
      while not env.step(np.zeros(12)).last():  # zero offsets: a fall in ~1 s
        pass
    return drawn
  first = levels(4)
  assert first == levels(4)
  # Two falls take the level down two steps; the jitter stays within 0.05.
  for drawn, level in zip(first, (0.5, 0.4, 0.3)):
    assert abs(drawn - level) <= 0.05 + 1e-9


def test_an_episode_ends_as_a_truncation_the_set_time_after_crossing():
  env = cassie_suite.load("visual_single_gaps", terrain="gap", difficulty=0.0, seed=0,
                          end_after_crossing=0.1)
  env.reset()
  task, physics = env.task, env.physics
  base = task.walker.indices["base_q"]
  standing = physics.data.qpos.copy()
  with physics.reset_context():
    physics.data.qpos[:] = standing
    physics.data.qpos[base] = task.arena.geometry.far_edge_x + 1.05
  steps = []
  while True:
    ts = env.step(np.zeros(12))
    steps.append(ts)
    if ts.last():
      break
  # Crossed on the first step, ended 0.1 s (5 steps) later, not as a fall.
  assert len(steps) == 6 and task.end_reason == "crossed" and ts.discount == 1.0
  with pytest.raises(ValueError, match="end_after_crossing"):
    cassie_suite.load("visual_single_gaps", end_after_crossing=-1)


def _curriculum_batch():
  import functools  # pylint: disable=import-outside-toplevel
  from agents.training import vector_env  # pylint: disable=import-outside-toplevel
  factory = functools.partial(cassie_suite.load, "visual_single_slopes", terrain="slope",
                              difficulty={"start": 0.5, "step": 0.1, "jitter": 0.0})
  return vector_env.InProcessEnvironments(factory, [0, 1])


def _iteration(envs, seeds, steps):
  """One training iteration's worth: reseed and reset, then zero offsets (a
  fall in ~1 s); the difficulty of every episode begun, per environment."""
  drawn = [[] for _ in seeds]
  envs.reset_arrays(seeds)
  for i, env in enumerate(envs._envs):  # pylint: disable=protected-access
    drawn[i].append(env.task.difficulty)
  for _ in range(steps):
    step_type = envs.step_arrays(np.zeros((2, 12)))[0]
    for i, env in enumerate(envs._envs):  # pylint: disable=protected-access
      if step_type[i] == 0:  # FIRST: a new episode began
        drawn[i].append(env.task.difficulty)
  return drawn


def test_a_resumed_batch_carries_its_curricula_on_exactly():
  """Levels and the outcome of the episode cut by the iteration's end, as a
  checkpoint records them, make the next iteration the one an uninterrupted
  run collects; without them it starts over at the start level."""
  running = _curriculum_batch()
  _iteration(running, [11, 12], 70)  # a fall, then an episode under way
  states = running.curriculum_states()
  assert all(s["level"] < 0.5 and s["pending"] == [False, False] for s in states)
  going_on = _iteration(running, [13, 14], 120)
  resumed = _curriculum_batch()
  resumed.restore_curricula(states)
  assert _iteration(resumed, [13, 14], 120) == going_on
  assert resumed.curriculum_states() == running.curriculum_states()
  fresh = _curriculum_batch()
  assert _iteration(fresh, [13, 14], 120) != going_on
  with pytest.raises(ValueError, match="2 environments"):
    fresh.restore_curricula(states[:1])


def test_an_episode_that_ended_with_the_iteration_is_recorded_after_a_resume():
  """A fall on the iteration's last step is recorded at the next reset: the
  state carries it, so a resumed environment drops the level too."""
  make = lambda: cassie_suite.load("visual_single_slopes", terrain="slope", seed=3,
                                   difficulty={"start": 0.5, "step": 0.1, "jitter": 0.0})
  env = make()
  env.reset()
  while not env.step(np.zeros(12)).last():
    pass
  state = env.curriculum_state()
  assert state == {"level": 0.5, "pending": [False, True]}
  resumed = make()
  resumed.restore_curriculum(state)
  env.random_state.seed(9)
  resumed.random_state.seed(9)
  env.reset()
  resumed.reset()
  assert resumed.task.difficulty == env.task.difficulty == pytest.approx(0.4)
  with pytest.raises(ValueError, match="without a difficulty curriculum"):
    cassie_suite.load("visual_single_slopes", terrain="slope").restore_curriculum(state)


def test_a_regimen_carries_each_terrains_curriculum():
  make = lambda: cassie_suite.load("visual_single_gaps", seed=2,
                                   difficulty={"start": 0.5, "step": 0.1, "jitter": 0.0})
  env = make()
  for _ in range(2):
    env.reset()
    while not env.step(np.zeros(12)).last():
      pass
  state = env.curriculum_state()
  assert set(state) == {"gap"} and state["gap"]["pending"] == [False, True]
  resumed = make()
  resumed.restore_curriculum(state)
  assert resumed.curriculum_state() == state
  with pytest.raises(ValueError, match="'slope'"):
    resumed.restore_curriculum({"slope": state["gap"]})
