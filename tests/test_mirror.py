"""Mirror maps are a symmetry of the physics."""
import numpy as np
import pytest

import cassie_suite
from agents.ppo import mirror as mirror_lib
from cassie_suite.walkers import mirror


def test_maps_are_involutions():
  for m in (mirror.action_mirror(), mirror.robot_state_mirror()):
    x = np.random.RandomState(0).normal(size=len(m[0]))
    np.testing.assert_allclose(mirror.apply(m, mirror.apply(m, x)), x)


def test_robot_state_map_matches_the_framework_list():
  # output[i] = sign * input[|m_i|] (0.01 standing in for index 0).
  ref = [0.01, -1, 2, -3, -4, 5, -6, -12, -13, 14, 15, 16, -7, -8, 9, 10, 11,
         -22, -23, 24, 25, 26, -17, -18, 19, 20, 21, 29, 30, 27, 28, 33, 34, 31, 32]
  perm, sign = mirror.robot_state_mirror()
  np.testing.assert_array_equal(perm, [int(abs(r)) for r in ref])
  np.testing.assert_array_equal(sign, np.sign(ref))


def _run(env, action, steps=10):
  env.reset()
  for _ in range(steps):
    ts = env.step(action)
  return env.task.walker.robot_state(env.physics), env.task.walker.pelvis_position(env.physics)


def test_mirrored_action_gives_mirrored_motion():
  env = cassie_suite.load("blind", command=(0.0, 0.0, 0.0), seed=1)
  # Same start (facing +x at the origin, symmetric standing pose).
  env.task._start = lambda random_state, arena: (0.0, 0.0, 0.0)
  action = np.random.RandomState(2).normal(0.0, 0.15, 10)
  state, pos = _run(env, action)
  m_state, m_pos = _run(env, mirror.apply(mirror.action_mirror(), action))
  mirrored = mirror.apply(mirror.robot_state_mirror(), state)
  # Orientation and joint angles agree to 2 mm-rad; velocities to 0.02 (of
  # values up to ~2): the figures' two legs are mirror images only to the
  # printed digits, and the contacts amplify that a little.
  positions = np.r_[0:4, 7:17, 27:31]
  velocities = np.r_[4:7, 17:27, 31:35]
  np.testing.assert_allclose(mirrored[positions], m_state[positions], atol=2e-3)
  np.testing.assert_allclose(mirrored[velocities], m_state[velocities], atol=2e-2)
  np.testing.assert_allclose(pos * [1, -1, 1], m_pos, atol=1e-3)
  # The motion is not trivially symmetric on its own.
  assert np.abs(state - m_state).max() > 1e-2


def test_task_mirror_maps_cover_the_observation():
  env = cassie_suite.load("blind")
  ts = env.reset()
  flat = np.concatenate(list(ts.observation.values()))
  maps = env.task.mirror_maps()
  assert len(maps.obs_perm) == flat.size == 46
  mirror = lambda x: mirror_lib.mirror_observation(mirror_lib.as_mirror_maps(maps), x)
  np.testing.assert_allclose(mirror(mirror(flat)), flat, atol=1e-6)  # an involution
  assert sorted(maps.act_perm) == list(range(10))


def test_mirrored_gait_and_phase_offset_are_what_the_mirrored_clock_shows():
  """Mirroring swaps the legs, so the right leg's shift s_R = 0.5 + phi
  becomes 1 - s_R = 0.5 - phi, with the left leg still the reference: the
  mirrored gait must be one a real episode shows (s_L = 0), and the mirrored
  phase-offset action is -phi (issue 29: the old map fed s_L = 0.5 and kept
  the sign of phi)."""
  env = cassie_suite.load("visual_single_slopes", seed=0)
  ts = env.reset()
  ts = env.step(np.r_[np.zeros(10), 0.0, 0.1])
  maps = mirror_lib.as_mirror_maps(env.task.mirror_maps())
  flat = np.concatenate([np.asarray(v, float).ravel() for v in ts.observation.values()])
  gait = slice(38, 42)
  np.testing.assert_allclose(flat[gait], [0.5, 0.5, 0.0, 0.6])
  mirrored = mirror_lib.mirror_observation(maps, flat)
  np.testing.assert_allclose(mirrored[gait], [0.5, 0.5, 0.0, 0.4], atol=1e-6)
  # The mirrored clock is the clock of legs with those shifts: left leg at
  # the old right leg's phase, right leg half a cycle minus phi behind... the
  # same actual leg phases, swapped.
  clock = env.task.clock
  left, right = clock.leg_phases()
  angle = 2 * np.pi * np.array([right, left])
  np.testing.assert_allclose(mirrored[42:46], [np.sin(angle[0]), np.cos(angle[0]),
                                               np.sin(angle[1]), np.cos(angle[1])], atol=1e-6)
  assert (right - left) % 1.0 == pytest.approx(0.6)
  assert (left - right) % 1.0 == pytest.approx(mirrored[41])  # the mirrored s_R
  # The phase-offset action flips sign; the clock speed keeps it.
  action = np.r_[np.zeros(10), 0.3, 0.1]
  mirrored_action = action[maps.act_perm] * maps.act_sign
  np.testing.assert_allclose(mirrored_action[10:], [0.3, -0.1])
