"""The study's Table I as tasks."""
import dm_env
import numpy as np
import pytest

import cassie_suite
from cassie_suite import regimen_environment, regimens


class _Dummy(dm_env.Environment):
  """A one-step stand-in for a terrain's environment."""

  def __init__(self, terrain):
    self.terrain = terrain

  def reset(self):
    return dm_env.restart(np.zeros(1))

  def step(self, action):
    return dm_env.termination(0.0, np.zeros(1))

  def observation_spec(self):
    return dm_env.specs.Array((1,), float)

  def action_spec(self):
    return dm_env.specs.Array((12,), float)


def test_table_one():
  r = regimens.REGIMENS
  assert dict(r["standard"].frequencies) == dict(flat=0.03, hills=0.07, ridges=0.20, blocks=0.35, stairs=0.35)
  assert dict(r["multi"].frequencies) == dict(slope=0.25, dropoff=0.25, bridge=0.25, gap=0.25)
  assert r["combined"].frequencies["blocks"] == r["combined"].frequencies["stairs"] == 0.175
  assert sum(r["combined"].frequencies.values()) == pytest.approx(1.0)
  assert r["single_gaps"].terrains == ("gap",)
  assert r["combined"].command_for("gap") == (0.8, 0.0, 0.0)
  assert r["combined"].command_for("hills") is None


@pytest.mark.parametrize("name", sorted(regimens.REGIMENS))
def test_terrain_frequencies_over_many_resets(name):
  regimen = regimens.REGIMENS[name]
  env = regimen_environment.RegimenEnvironment(regimen, lambda t, s: _Dummy(t), seed=0)
  n = 20000
  counts = {t: 0 for t in regimen.terrains}
  for _ in range(n):
    env.reset()
    counts[env.current.terrain] += 1
  for terrain, p in regimen.frequencies.items():
    # Within 4 binomial standard deviations (a false alarm about 1 in 16000).
    sd = np.sqrt(p * (1 - p) / n)
    assert abs(counts.get(terrain, 0) / n - p) <= 4 * sd + 1e-12, (terrain, counts)


@pytest.mark.parametrize("name", [t for t in cassie_suite.ALL_TASKS if t.startswith("visual_")])
def test_every_visual_task_resets_and_steps(name):
  env = cassie_suite.load(name, seed=1)
  ts = env.reset()
  assert sum(v.size for v in ts.observation.values()) == 46 + 600
  assert env.action_spec().shape == (12,)
  for _ in range(3):
    ts = env.step(np.zeros(12))
  assert np.isfinite(ts.reward)
  assert 0.0 <= env.task.difficulty <= 1.0
  if env.task.terrain_name in ("slope", "dropoff", "gap", "bridge"):
    np.testing.assert_allclose(env.task.command, [0.8, 0, 0])


def test_difficulty_is_drawn_per_episode():
  env = cassie_suite.load("visual_single_gaps", seed=3)
  ds = []
  for _ in range(30):
    env.reset()
    ds.append(env.task.difficulty)
    assert env.task.arena.geometry.parameter == pytest.approx(1.0 * env.task.difficulty)
  assert min(ds) < 0.2 and max(ds) > 0.8


def test_zero_visual_actions_leave_the_blind_clock():
  env = cassie_suite.load("visual_single_bridges", seed=0)
  env.reset()
  phase = env.task.clock.phase
  env.step(np.zeros(12))
  assert env.task.clock.phase == pytest.approx((phase + 0.02 / 0.7) % 1.0)
  assert env.task.clock.phase_offset == 0.0
  phase = env.task.clock.phase
  env.step(np.r_[np.zeros(10), 0.5, 0.1])  # 1.5 x speed, 0.1 cycle offset
  assert env.task.clock.phase == pytest.approx((phase + 1.5 * 0.02 / 0.7) % 1.0)
  assert env.task.clock.phase_offset == pytest.approx(0.1)


def test_height_map_mirror_flips_across():
  env = cassie_suite.load("visual_standard", terrain="flat")
  maps = env.task.mirror_maps()
  hm = np.arange(600).reshape(20, 30)
  flat_obs = np.r_[np.zeros(46), hm.ravel()]
  mirrored = flat_obs[maps.obs_perm] * maps.obs_sign + maps.obs_offset
  np.testing.assert_array_equal(mirrored[46:].reshape(20, 30), hm[::-1])


def test_reseed_replays_a_fresh_environment():
  def episodes(env):
    out = []
    for _ in range(4):
      ts = env.reset()
      out.append((env.task.terrain_name, env.task.difficulty,
                  np.concatenate(list(ts.observation.values()))))
    return out
  used = cassie_suite.load("visual_multi", seed=5)
  episodes(used)  # advance it
  used.reseed(9)
  fresh = cassie_suite.load("visual_multi", seed=9)
  for (t1, d1, o1), (t2, d2, o2) in zip(episodes(used), episodes(fresh)):
    assert t1 == t2 and d1 == d2
    np.testing.assert_array_equal(o1, o2)
