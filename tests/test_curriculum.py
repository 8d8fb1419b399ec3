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
