"""Cassie as a composer Entity, in the style of dm_control.locomotion walkers.

The MJCF (assets/cassie.xml) is the project's own, generated from the robot's
figures by tools/build_cassie_mjcf.py. The study's PD controller runs inside
MuJoCo as position servos, so a control step's 40 physics sub-steps never
enter Python: `ctrl` holds PD targets (action + standing offset).
"""
import os

import mujoco
import numpy as np
from dm_control import composer, mjcf
from dm_control.composer.observation import observable

from cassie_suite.arenas import base as arena_base
from cassie_suite.walkers import mirror

_XML_PATH = os.path.join(os.path.dirname(__file__), "assets", "cassie.xml")

SIDES = ("left", "right")
MOTOR_NAMES = tuple(f"{side}-{m}" for side in SIDES
                    for m in ("hip-roll", "hip-yaw", "hip-pitch", "knee", "foot"))
# The shin and tarsus are not driven; their encoders are part of the state.
PASSIVE_JOINT_NAMES = ("left-shin", "left-tarsus", "right-shin", "right-tarsus")
FOOT_GEOM_NAMES = ("left-foot", "right-foot")
# The upper body: its touching the terrain is a fall (`tasks/termination.py`).
# Every other collision geom but the feet is a lower-leg part: a stumble.
FALL_GEOM_NAMES = ("cassie-pelvis-geom", "left-hip-pitch-geom", "right-hip-pitch-geom")

# Standing offset added to every action (rad). The public framework used
# +0.0045 for both hip rolls; we mirror it (-0.0045 on the right) so that the
# offset, like the robot, is left-right symmetric.
STANDING_OFFSET = np.array([0.0045, 0.0, 0.4973, -1.1997, -1.5968,
                            -0.0045, 0.0, 0.4973, -1.1997, -1.5968])
KP = np.array([80, 80, 110, 110, 50] * 2, dtype=float)
KD = np.array([8, 8, 10, 10, 5] * 2, dtype=float)
TORQUE_LIMIT = np.array([112.5, 112.5, 195.2, 195.2, 45.0] * 2)

# Joint angles of the reference standing pose (the figures' reset pose; the
# right hip roll mirrored), in joint order of the MJCF after the base.
_REFERENCE_JOINT_QPOS = {
    "left-hip-roll": 0.0045, "left-hip-yaw": 0.0, "left-hip-pitch": 0.4973,
    "left-achilles-rod": (0.9785, -0.0164, 0.01787, -0.2049),
    "left-knee": -1.1997, "left-shin": 0.0, "left-tarsus": 1.4267,
    "left-heel-spring": 0.0, "left-foot-crank": -1.5244,
    "left-plantar-rod": 1.5244, "left-foot": -1.5968,
    "right-hip-roll": -0.0045, "right-hip-yaw": 0.0, "right-hip-pitch": 0.4973,
    "right-achilles-rod": (0.9786, 0.00386, -0.01524, -0.2051),
    "right-knee": -1.1997, "right-shin": 0.0, "right-tarsus": 1.4267,
    "right-heel-spring": 0.0, "right-foot-crank": -1.5244,
    "right-plantar-rod": 1.5244, "right-foot": -1.5968,
}
_FOOT_CAPSULE_RADIUS = 0.02
# Sensor block layout (see the <sensor> section of the MJCF).
_SENSORS = ("left-foot-force", "right-foot-force", "left-foot-pos", "left-foot-quat",
            "left-foot-linvel", "left-foot-angvel", "right-foot-pos", "right-foot-quat",
            "right-foot-linvel", "right-foot-angvel", "pelvis-linacc")


def yaw_quaternion(yaw):
  return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def quat_multiply(a, b):
  aw, ax, ay, az = a
  bw, bx, by, bz = b
  return np.array([aw * bw - ax * bx - ay * by - az * bz,
                   aw * bx + ax * bw + ay * bz - az * by,
                   aw * by - ax * bz + ay * bw + az * bx,
                   aw * bz + ax * by - ay * bx + az * bw])


class Cassie(composer.Entity):
  """The Cassie biped: 10 PD-servoed motors, shin and heel springs, closed chains."""

  def _build(self, name="walker"):
    self._mjcf_root = mjcf.from_path(_XML_PATH)
    self._mjcf_root.model = name
    self._actuators = tuple(self._mjcf_root.find("actuator", n) for n in MOTOR_NAMES)
    self._motor_joints = tuple(self._mjcf_root.find("joint", n) for n in MOTOR_NAMES)
    self._passive_joints = tuple(self._mjcf_root.find("joint", n) for n in PASSIVE_JOINT_NAMES)
    self._foot_geoms = tuple(self._mjcf_root.find("geom", n) for n in FOOT_GEOM_NAMES)
    self._sensors = tuple(self._mjcf_root.find("sensor", n) for n in _SENSORS)
    self._toe_heel_sites = tuple(self._mjcf_root.find("site", f"{s}-{p}")
                                 for s in SIDES for p in ("toe", "heel"))
    # Yaw (rad) the pelvis orientation in the robot state is expressed
    # relative to: the task keeps it at the commanded heading.
    self.heading_reference = 0.0
    self._idx = None

  def _build_observables(self):
    return CassieObservables(self)

  @property
  def mjcf_model(self):
    return self._mjcf_root

  @property
  def actuators(self):
    return self._actuators

  @property
  def root_body(self):
    return self._mjcf_root.find("body", "cassie-pelvis")

  @property
  def foot_geoms(self):
    return self._foot_geoms

  @property
  def collision_geoms(self):
    return tuple(g for g in self._mjcf_root.find_all("geom")
                 if g.dclass is not None and g.dclass.dclass == "collision")

  @property
  def fall_geoms(self):
    """Pelvis, hips and thighs: their touching the terrain is a fall."""
    return tuple(self._mjcf_root.find("geom", n) for n in FALL_GEOM_NAMES)

  @property
  def stumble_geoms(self):
    """Shins, tarsi, heel springs, plantar rods: touching the terrain is a stumble."""
    skip = set(FALL_GEOM_NAMES) | set(FOOT_GEOM_NAMES)
    return tuple(g for g in self.collision_geoms if g.name not in skip)

  # --- Index tables, computed once per compiled model. ---------------------

  def after_compile(self, physics, random_state):
    del random_state
    model = physics.model
    if self._idx is not None and self._idx["model"] is model.ptr:
      return  # already done for this compiled model (the task may ask first)
    free = mjcf.get_frame_freejoint(self._mjcf_root)
    if free is None:
      raise RuntimeError("Cassie must be attached with arena.add_free_entity().")
    base_q = physics.bind(free).qposadr.item()
    base_v = physics.bind(free).dofadr.item()
    sensor_ids = physics.bind(self._sensors).element_id
    adr = model.sensor_adr[sensor_ids]
    self._idx = {
        "model": model.ptr,
        "base_q": base_q, "base_v": base_v,
        "motor_q": np.array(physics.bind(self._motor_joints).qposadr),
        "motor_v": np.array(physics.bind(self._motor_joints).dofadr),
        "passive_q": np.array(physics.bind(self._passive_joints).qposadr),
        "passive_v": np.array(physics.bind(self._passive_joints).dofadr),
        "sensor_start": int(adr[0]),
        "pelvis_body": physics.bind(self.root_body).element_id,
        "collision_geoms": np.array(physics.bind(self.collision_geoms).element_id),
        "foot_geoms": np.array(physics.bind(self._foot_geoms).element_id),
        "fall_geoms": np.array(physics.bind(self.fall_geoms).element_id),
        "stumble_geoms": np.array(physics.bind(self.stumble_geoms).element_id),
        "toe_heel_sites": np.array(physics.bind(self._toe_heel_sites).element_id),
        "actuators": np.array(physics.bind(self._actuators).element_id),
    }
    # The sensors are declared as one contiguous block; check it is still one.
    sizes = model.sensor_dim[sensor_ids]
    if not np.array_equal(adr, adr[0] + np.concatenate([[0], np.cumsum(sizes)[:-1]])):
      raise RuntimeError("Cassie's sensors are not contiguous in the compiled model.")
    self._idx["sensor_stop"] = int(adr[-1] + sizes[-1])
    walker_joints = [j for j in self._mjcf_root.find_all("joint")]
    self._idx["joints_q"] = np.concatenate([
        np.arange(physics.bind(j).qposadr.item(),
                  physics.bind(j).qposadr.item() + (4 if j.type == "ball" else 1))
        for j in walker_joints])
    self._standing = _settle_standing_pose(self, physics, walker_joints)

  @property
  def indices(self):
    if self._idx is None:
      raise RuntimeError("Cassie's physics has not been compiled yet.")
    return self._idx

  # --- Pose. -----------------------------------------------------------------

  def set_standing_pose(self, physics, xy, ground_z, yaw):
    """Places Cassie standing, feet touching ground at height `ground_z`, facing `yaw`."""
    idx = self.indices
    joints_q, pelvis_height = self._standing
    q = physics.data.qpos
    q[idx["base_q"]:idx["base_q"] + 3] = [xy[0], xy[1], ground_z + pelvis_height]
    q[idx["base_q"] + 3:idx["base_q"] + 7] = yaw_quaternion(yaw)
    q[idx["joints_q"]] = joints_q
    physics.data.qvel[:] = 0.0
    physics.data.ctrl[idx["actuators"]] = STANDING_OFFSET

  # --- State read-outs (cheap: numpy slices of MuJoCo's arrays). -------------

  def pelvis_position(self, physics):
    b = self.indices["base_q"]
    return physics.data.qpos[b:b + 3].copy()

  def pelvis_quaternion(self, physics):
    b = self.indices["base_q"]
    return physics.data.qpos[b + 3:b + 7].copy()

  def pelvis_yaw(self, physics):
    """The pelvis heading (rad, in (-pi, pi]): the yaw of its orientation."""
    b = self.indices["base_q"]
    w, x, y, z = physics.data.qpos[b + 3:b + 7]
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))

  def pelvis_linear_velocity(self, physics):
    """World-frame linear velocity of the pelvis (m/s)."""
    b = self.indices["base_v"]
    return physics.data.qvel[b:b + 3].copy()

  def heading_frame_velocity(self, physics):
    """The pelvis linear velocity in the `heading_reference` frame (m/s).

    Forward, left, up, in the frame the robot state's orientation is told
    in: what a state estimator reports, turned so that its second value is
    the sideways speed off the commanded heading.
    """
    v = self.pelvis_linear_velocity(physics)
    c, s = np.cos(self.heading_reference), np.sin(self.heading_reference)
    return np.array([c * v[0] + s * v[1], c * v[1] - s * v[0], v[2]])

  def pelvis_angular_velocity(self, physics):
    """Body-frame angular velocity of the pelvis (rad/s)."""
    b = self.indices["base_v"]
    return physics.data.qvel[b + 3:b + 6].copy()

  def sensor_block(self, physics):
    """All of Cassie's sensors, one slice; unpack with `unpack_sensors`."""
    idx = self.indices
    return physics.data.sensordata[idx["sensor_start"]:idx["sensor_stop"]]

  def robot_state(self, physics):
    """The 35-value proprioceptive state (clock_walking_facts 1.4 layout).

    0-3 pelvis quaternion relative to `heading_reference`; 4-6 pelvis angular
    velocity (body frame); 7-16 motor positions (left then right); 17-26 motor
    velocities; 27-30 shin, tarsus positions (left, right); 31-34 velocities.
    """
    idx = self.indices
    q, v = physics.data.qpos, physics.data.qvel
    b, bv = idx["base_q"], idx["base_v"]
    quat = quat_multiply(yaw_quaternion(-self.heading_reference), q[b + 3:b + 7])
    return np.concatenate([
        quat, v[bv + 3:bv + 6], q[idx["motor_q"]], v[idx["motor_v"]],
        q[idx["passive_q"]], v[idx["passive_v"]]])

  def motor_torques(self, physics):
    """Joint-side torques the PD servos apply now (N m)."""
    return physics.data.actuator_force[self.indices["actuators"]].copy()

  def toe_heel_positions(self, physics):
    """World positions (2 feet x [toe, heel] x 3) of the foot capsules' end points."""
    return physics.data.site_xpos[self.indices["toe_heel_sites"]].reshape(2, 2, 3).copy()

  def foot_bottom_heights(self, physics):
    """World z of the lowest point of each foot capsule (left, right)."""
    z = physics.data.site_xpos[self.indices["toe_heel_sites"], 2].reshape(2, 2)
    return z.min(axis=1) - _FOOT_CAPSULE_RADIUS

  def ground_height_below_pelvis(self, physics):
    """Height of the terrain under the pelvis, by a ray cast that sees only terrain."""
    pos = self.pelvis_position(physics)
    geomid = np.zeros(1, dtype=np.int32)
    groups = np.zeros(6, dtype=np.uint8)
    groups[arena_base.TERRAIN_GEOM_GROUP] = 1
    dist = mujoco.mj_ray(physics.model.ptr, physics.data.ptr, pos, np.array([0., 0., -1.]),
                         groups, 1, -1, geomid)
    return pos[2] - dist if dist >= 0 else -np.inf

  def mirror_maps(self):
    return {"robot_state": mirror.robot_state_mirror(), "action": mirror.action_mirror()}


_UNPACK = {
    "foot_force": np.arange(0, 6).reshape(2, 3),
    "foot_pos": np.r_[6:9, 19:22].reshape(2, 3),
    "foot_quat": np.r_[9:13, 22:26].reshape(2, 4),
    "foot_linvel": np.r_[13:16, 26:29].reshape(2, 3),
    "foot_angvel": np.r_[16:19, 29:32].reshape(2, 3),
    "pelvis_linacc": np.arange(32, 35),
}


def unpack_sensors(block):
  """Splits `Cassie.sensor_block` into named arrays (copies)."""
  return {name: block[index] for name, index in _UNPACK.items()}


def _settle_standing_pose(walker, physics, walker_joints):
  """Finds a standing pose with the closed chains closed and feet on z = 0.

  The figures' reset pose violates the rod constraints by a few mm. We hold
  the pelvis still, turn contacts off, hold the PD targets at the standing
  offset and let the constraints pull the chains shut; then lower the pelvis
  until the lowest foot point touches the ground. Done once per compile.
  """
  idx = walker.indices
  model, data = physics.model.ptr, physics.data.ptr
  saved_q, saved_v = physics.data.qpos.copy(), physics.data.qvel.copy()
  saved_ctrl, saved_flags = physics.data.ctrl.copy(), model.opt.disableflags
  reference = np.concatenate([np.atleast_1d(_REFERENCE_JOINT_QPOS[j.name]) for j in walker_joints])
  b = idx["base_q"]
  base = np.array([0.0, 0.0, 1.01, 1.0, 0.0, 0.0, 0.0])
  physics.data.qpos[b:b + 7] = base
  physics.data.qpos[idx["joints_q"]] = reference
  physics.data.qvel[:] = 0.0
  physics.data.ctrl[idx["actuators"]] = STANDING_OFFSET
  model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
  try:
    for _ in range(600):
      mujoco.mj_step(model, data)
      physics.data.qpos[b:b + 7] = base
      physics.data.qvel[idx["base_v"]:idx["base_v"] + 6] = 0.0
    physics.data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    joints_q = physics.data.qpos[idx["joints_q"]].copy()
    pelvis_height = base[2] - walker.foot_bottom_heights(physics).min()
  finally:
    model.opt.disableflags = saved_flags
    physics.data.qpos[:], physics.data.qvel[:] = saved_q, saved_v
    physics.data.ctrl[:] = saved_ctrl
    mujoco.mj_forward(model, data)
  return joints_q, pelvis_height


class CassieObservables(composer.Observables):
  """Observables declared on the walker; tasks enable what they need."""

  @composer.observable
  def robot_state(self):
    return observable.Generic(self._entity.robot_state)

  @composer.observable
  def pelvis_linear_velocity(self):
    return observable.Generic(self._entity.pelvis_linear_velocity)

  @composer.observable
  def heading_frame_velocity(self):
    return observable.Generic(self._entity.heading_frame_velocity)

  @composer.observable
  def pelvis_height(self):
    """Pelvis height above the terrain directly beneath it (m)."""
    return observable.Generic(lambda physics: np.array(
        [self._entity.pelvis_position(physics)[2]
         - self._entity.ground_height_below_pelvis(physics)]))

  @composer.observable
  def foot_positions(self):
    return observable.Generic(
        lambda physics: unpack_sensors(self._entity.sensor_block(physics))["foot_pos"].ravel().copy())

  @composer.observable
  def foot_quaternions(self):
    return observable.Generic(
        lambda physics: unpack_sensors(self._entity.sensor_block(physics))["foot_quat"].ravel().copy())

  @composer.observable
  def foot_contact_forces(self):
    """Net contact force on each foot (N, 3 values per foot, left then right)."""
    return observable.Generic(
        lambda physics: unpack_sensors(self._entity.sensor_block(physics))["foot_force"].ravel().copy())
