"""The walker: model, order of joints and actuators, PD servos, standing pose."""
import mujoco
import numpy as np
import pytest
from dm_control import mjcf

from cassie_suite.arenas import flat
from cassie_suite.walkers import cassie


@pytest.fixture(scope="module")
def rig():
  arena = flat.Flat()
  walker = cassie.Cassie()
  arena.add_free_entity(walker)
  physics = mjcf.Physics.from_mjcf_model(arena.mjcf_model)
  walker.after_compile(physics, None)
  return walker, physics


def test_model_compiles_with_the_figures_sizes(rig):
  walker, physics = rig
  assert physics.model.nq == 35 and physics.model.nv == 32 and physics.model.nu == 10
  assert physics.model.opt.timestep == 0.0005
  assert physics.model.neq == 4  # achilles and plantar rods, both legs


def test_total_mass(rig):
  walker, physics = rig
  mass = physics.bind(walker.mjcf_model.find_all("body")).mass.sum()
  assert mass == pytest.approx(33.312, abs=1e-3)


def test_actuator_and_joint_order(rig):
  walker, physics = rig
  assert tuple(a.name for a in walker.actuators) == cassie.MOTOR_NAMES
  assert [a.joint.name for a in walker.actuators] == list(cassie.MOTOR_NAMES)
  # The 35-value state reads motors in the figures' qpos order.
  assert list(walker.indices["motor_q"]) == [7, 8, 9, 14, 20, 21, 22, 23, 28, 34]
  assert list(walker.indices["passive_q"]) == [15, 16, 29, 30]
  assert list(walker.indices["motor_v"]) == [6, 7, 8, 12, 18, 19, 20, 21, 25, 31]


def test_pd_torque_is_the_formula_within_limits(rig):
  walker, physics = rig
  rng = np.random.RandomState(0)
  idx = walker.indices
  for scale in (0.05, 3.0):  # small errors stay linear; large ones saturate
    q = physics.data.qpos[idx["motor_q"]] + rng.normal(0, 0.05, 10)
    qd = rng.normal(0, 1.0, 10)
    target = q + rng.normal(0, scale, 10)
    physics.data.qpos[idx["motor_q"]] = q
    physics.data.qvel[idx["motor_v"]] = qd
    physics.data.ctrl[idx["actuators"]] = target
    mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
    expected = np.clip(cassie.KP * (target - q) - cassie.KD * qd,
                       -cassie.TORQUE_LIMIT, cassie.TORQUE_LIMIT)
    np.testing.assert_allclose(walker.motor_torques(physics), expected, rtol=1e-9, atol=1e-9)
  assert np.any(np.abs(expected) == cassie.TORQUE_LIMIT)


def test_standing_pose_is_consistent(rig):
  walker, physics = rig
  walker.set_standing_pose(physics, (1.0, -2.0), 0.0, 0.7)
  mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
  eq = physics.data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
  assert np.abs(physics.data.efc_pos[eq]).max() < 1e-4  # closed chains shut (< 0.1 mm)
  feet = walker.foot_bottom_heights(physics)
  np.testing.assert_allclose(feet.min(), 0.0, atol=1e-6)  # touching, not sunk
  assert feet.max() < 2e-3
  np.testing.assert_allclose(walker.pelvis_position(physics)[:2], [1.0, -2.0])
  assert walker.ground_height_below_pelvis(physics) == pytest.approx(0.0, abs=1e-9)


def test_robot_state_layout(rig):
  walker, physics = rig
  walker.set_standing_pose(physics, (0.0, 0.0), 0.0, 0.5)
  walker.heading_reference = 0.5
  state = walker.robot_state(physics)
  assert state.shape == (35,)
  np.testing.assert_allclose(state[:4], [1, 0, 0, 0], atol=1e-12)  # facing the heading
  np.testing.assert_allclose(state[7:17], physics.data.qpos[walker.indices["motor_q"]])
  walker.heading_reference = 0.0
  np.testing.assert_allclose(walker.robot_state(physics)[:4], cassie.yaw_quaternion(0.5))
