"""Every reward term on constructed states with known values."""
import math

import numpy as np
import pytest

from cassie_suite.tasks import rewards


def state(**kw):
  base = dict(
      command=np.array([0.0, 0.0, 0.0]), heading=0.0,
      pelvis_velocity=np.zeros(3), pelvis_quat=np.array([1.0, 0, 0, 0]),
      pelvis_angvel=np.zeros(3), pelvis_linacc=np.array([0.0, 0.0, 9.81]),
      foot_force=np.zeros(2), foot_speed=np.zeros(2), foot_height=np.array([0.1, 0.1]),
      foot_quat=np.array([[1.0, 0, 0, 0], [1.0, 0, 0, 0]]),
      swing_force=[0.0, 0.0], swing_height=[0.0, 0.0],
      action=np.zeros(10), previous_action=None, torque=np.zeros(10))
  base.update(kw)
  return rewards.StepState(**base)


def test_weights_sum_to_one_and_perfect_state_earns_all():
  assert sum(t.weight for t in rewards.TERMS) == pytest.approx(1.0)
  terms = rewards.reward_terms(state())
  assert sum(terms.values()) == pytest.approx(1.0)


def test_velocity_terms_rotate_the_command_into_the_world():
  # Heading +90 deg: a forward command of 1 m/s means world +y.
  s = state(command=np.array([1.0, 0.0, 0.0]), heading=math.pi / 2,
            pelvis_velocity=np.array([0.0, 0.5, 0.0]))
  assert rewards.x_velocity(s) == pytest.approx(0.0, abs=1e-12)
  assert rewards.y_velocity(s) == pytest.approx(0.5)
  assert rewards.reward_terms(s)["y_vel"] == pytest.approx(0.1 * math.exp(-1.0))
  # Errors under 0.05 m/s are forgiven.
  assert rewards.x_velocity(state(pelvis_velocity=np.array([0.04, 0, 0]))) == 0.0


def test_orientation_terms():
  half_turn = np.array([0.0, 0.0, 0.0, 1.0])  # 180 deg about z
  assert rewards.base_orientation(state(pelvis_quat=half_turn)) == pytest.approx(1.0)
  tilt = np.array([math.cos(0.1), math.sin(0.1), 0, 0])
  assert rewards.base_orientation(state(pelvis_quat=tilt)) == pytest.approx(math.sin(0.1) ** 2)
  small = np.array([math.cos(0.05), math.sin(0.05), 0, 0])  # under the 0.005 deadband
  assert rewards.base_orientation(state(pelvis_quat=small)) == 0.0
  s = state(foot_quat=np.array([[1.0, 0, 0, 0], half_turn]))
  assert rewards.left_foot_orientation(s) == pytest.approx(0.0)
  assert rewards.right_foot_orientation(s) == pytest.approx(1.0)


def test_foot_force_velocity_follow_the_clock():
  s = state(swing_force=[1.0, 0.0], foot_force=np.array([75.0, 300.0]), foot_speed=np.array([2.0, 0.5]))
  assert rewards.left_foot_force_velocity(s) == pytest.approx(1.0)   # swing: force counts
  assert rewards.right_foot_force_velocity(s) == pytest.approx(0.5)  # stance: speed counts


def test_foot_height():
  assert rewards.desired_foot_height(0.8) == pytest.approx(0.1)
  assert rewards.desired_foot_height(1.5) == pytest.approx(0.15)
  assert rewards.desired_foot_height(5.0) == pytest.approx(0.3)
  s = state(swing_height=[1.0, 0.5], foot_height=np.array([0.0, 0.2]))
  assert rewards.left_foot_height(s) == pytest.approx(0.01)
  assert rewards.right_foot_height(s) == pytest.approx(0.5 * 0.01)


def test_action_torque_and_base_terms():
  a = np.arange(10, dtype=float)
  s = state(action=a, previous_action=a - 1.0, torque=np.full(10, -8.0),
            pelvis_linacc=np.array([3.0, 4.0, 9.81]), pelvis_angvel=np.array([0.0, 3.0, 4.0]))
  assert rewards.hip_action(s) == pytest.approx(0 + 1 + 5 + 6)
  assert rewards.action_change(s) == pytest.approx(1.0)
  assert rewards.action_change(state()) == 0.0  # no previous action
  assert rewards.hip_torque(s) == pytest.approx(8.0)
  assert rewards.base_translational_acceleration(s) == pytest.approx(5.0)
  # The framework's dead term, fixed: it now sees the angular velocity.
  assert rewards.base_rotational_velocity(s) == pytest.approx(5.0)
  assert rewards.reward_terms(s)["base_rotvel"] == pytest.approx(0.025 * math.exp(-10.0))


def test_deadbands_can_be_narrowed_and_are_checked():
  small = np.array([math.cos(0.05), math.sin(0.05), 0, 0])  # distance sin(0.05)^2 = 0.0025
  none = rewards.Deadbands.from_dict({"velocity": 0, "orientation": 0})
  assert rewards.base_orientation(state(pelvis_quat=small, deadbands=none)) == pytest.approx(
      math.sin(0.05) ** 2)
  slow = np.array([0.04, -0.03, 0])
  assert rewards.x_velocity(state(pelvis_velocity=slow, deadbands=none)) == pytest.approx(0.04)
  assert rewards.y_velocity(state(pelvis_velocity=slow, deadbands=none)) == pytest.approx(0.03)
  # Keys left out keep the framework's bands.
  only_velocity = rewards.Deadbands.from_dict({"velocity": 0.01})
  assert only_velocity.orientation == 0.005
  assert rewards.Deadbands.from_dict(None) == rewards.FRAMEWORK_DEADBANDS
  with pytest.raises(ValueError, match="unknown deadband key"):
    rewards.Deadbands.from_dict({"yaw": 0.0})
  with pytest.raises(ValueError, match="velocity must be a number >= 0"):
    rewards.Deadbands.from_dict({"velocity": -0.1})
  with pytest.raises(ValueError, match="must be a dict"):
    rewards.Deadbands.from_dict(0.0)


def test_with_kernels_changes_only_the_named_terms():
  terms = rewards.with_kernels({"x_vel": {"weight": 0.2}, "base_orientation": {"scale": 100}})
  by_name = {t.name: t for t in terms}
  assert (by_name["x_vel"].weight, by_name["x_vel"].scale) == (0.2, 2.0)
  assert (by_name["base_orientation"].weight, by_name["base_orientation"].scale) == (0.1, 100.0)
  assert [t.name for t in terms] == [t.name for t in rewards.TERMS]
  assert all(a == b for a, b in zip(terms, rewards.TERMS) if a.name not in ("x_vel", "base_orientation"))
  s = state(pelvis_velocity=np.array([0.5, 0, 0]))
  assert rewards.reward_terms(s, terms)["x_vel"] == pytest.approx(0.2 * math.exp(-1.0))
  assert rewards.with_kernels(None) is rewards.TERMS
  with pytest.raises(ValueError, match="unknown reward term"):
    rewards.with_kernels({"speed": {"weight": 1}})
  with pytest.raises(ValueError, match="'weight' and/or 'scale'"):
    rewards.with_kernels({"x_vel": {"kernel": 1}})
  with pytest.raises(ValueError, match="scale must be a number >= 0"):
    rewards.with_kernels({"x_vel": {"scale": float("nan")}})


def test_velocity_terms_use_the_tracked_velocity_when_given():
  s = state(pelvis_velocity=np.array([0.9, 0.3, 0]), tracked_velocity=np.array([0.1, -0.2, 0]))
  assert rewards.x_velocity(s) == pytest.approx(0.1)
  assert rewards.y_velocity(s) == pytest.approx(0.2)


def test_slow_down_free_costs_only_speed_above_the_command_or_backwards():
  command = np.array([0.8, 0.0, 0.0])
  for speed, strict, relaxed in ((0.3, 0.5, 0.0), (0.8, 0.0, 0.0), (1.1, 0.3, 0.3),
                                 (-0.2, 1.0, 0.2)):
    for heading in (0.0, 0.7):  # forward is along the commanded heading
      velocity = speed * np.array([math.cos(heading), math.sin(heading), 0.0])
      s = state(command=command, heading=heading, pelvis_velocity=velocity)
      relaxed_s = state(command=command, heading=heading, pelvis_velocity=velocity,
                        slow_down_free=True)
      assert rewards.x_velocity(relaxed_s) == pytest.approx(relaxed), (speed, heading)
      if heading == 0.0:
        assert rewards.x_velocity(s) == pytest.approx(strict), speed


def test_the_relaxed_multi_task_runs_the_multi_regimen_with_slowing_down_free():
  import cassie_suite  # pylint: disable=import-outside-toplevel
  relaxed = cassie_suite.load("visual_multi_relaxed", seed=0)
  relaxed.reset()
  assert relaxed.task._slow_down_free  # pylint: disable=protected-access
  assert relaxed.regimen.name == "multi"
  strict = cassie_suite.load("visual_multi", seed=0)
  strict.reset()
  assert not strict.task._slow_down_free  # pylint: disable=protected-access
