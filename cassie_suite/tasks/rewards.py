"""The linear periodic clock reward, one small named function per term.

r = sum_k w_k exp(-s_k q_k), each q_k >= 0 a cost computed from `StepState`.
Weights and scales are the public Cassie framework's (they sum to 1). Its
base_rotvel term read an empty slice and was a constant 0.025; here it is
what it meant: the norm of the pelvis angular velocity.
"""
import dataclasses
import math
from typing import Optional

import numpy as np

HIP_ROLL_YAW = np.array([0, 1, 5, 6])  # motor indices of hip roll and yaw, both legs
FORCE_SCALE = 75.0   # N: foot force is measured in units of 75 N


def _non_negative(value, what):
  """`value` as a float if it is a finite number >= 0, else ValueError naming `what`."""
  if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
      np.isfinite(value) and value >= 0):
    raise ValueError(f"{what} must be a number >= 0, got {value!r}")
  return float(value)


@dataclasses.dataclass(frozen=True)
class Deadbands:
  """Errors below these cost nothing; the defaults are the framework's.

  The framework's orientation dead band, 0.005 in quaternion distance, is a
  free yaw error of about 8.1 degrees: walking 14 m that far off heading is
  2 m of drift at no cost. Training can narrow both (`from_dict`).
  """
  velocity: float = 0.05      # m/s, on each of the x and y velocity errors
  orientation: float = 0.005  # quaternion distance 1 - <q, q*>^2

  def __post_init__(self):
    for name in ("velocity", "orientation"):
      object.__setattr__(self, name, _non_negative(getattr(self, name), f"deadband {name}"))

  @classmethod
  def from_dict(cls, spec):
    """Dead bands from {"velocity": m/s, "orientation": distance}; keys left out keep defaults."""
    if spec is None:
      return cls()
    if isinstance(spec, cls):
      return spec
    if not isinstance(spec, dict):
      raise ValueError(f"deadbands must be a dict, got {spec!r}")
    unknown = sorted(set(spec) - {"velocity", "orientation"})
    if unknown:
      raise ValueError(f"unknown deadband key(s) {unknown}; allowed: ['orientation', 'velocity']")
    return cls(**spec)


FRAMEWORK_DEADBANDS = Deadbands()


@dataclasses.dataclass
class StepState:
  """What one control step's reward needs, read from the physics once."""
  command: np.ndarray            # (vx, vy, turn) in the heading frame
  heading: float                 # commanded heading (rad)
  pelvis_velocity: np.ndarray    # world frame (m/s)
  pelvis_quat: np.ndarray        # world frame, (w, x, y, z)
  pelvis_angvel: np.ndarray      # body frame (rad/s)
  pelvis_linacc: np.ndarray      # world frame (m/s^2)
  foot_force: np.ndarray         # (2,) norm of net contact force on each foot (N)
  foot_speed: np.ndarray         # (2,) norm of the foot's 6-D velocity
  foot_height: np.ndarray        # (2,) foot height above the ground beneath it (m)
  foot_quat: np.ndarray          # (2, 4) world frame
  swing_force: np.ndarray        # (2,) swing weight, linear clock with p = 0.2
  swing_height: np.ndarray       # (2,) swing weight, linear clock with p = 0.7
  action: np.ndarray             # (10,) PD target offsets sent this step
  previous_action: Optional[np.ndarray]  # None on an episode's first step
  torque: np.ndarray             # (10,) joint torques (N m)
  deadbands: Deadbands = FRAMEWORK_DEADBANDS
  # What the x/y velocity terms compare with the command (world frame): the
  # pelvis velocity itself (None, the framework) or its moving average.
  tracked_velocity: Optional[np.ndarray] = None
  # True: the x term costs only forward speed above the command or below 0,
  # in the heading frame (slowing down is free: the study's future work).
  slow_down_free: bool = False


def quaternion_distance(q1, q2):
  """1 - <q1, q2>^2: 0 for the same orientation, 1 for opposite."""
  return 1.0 - float(np.dot(q1, q2)) ** 2


def heading_quaternion(yaw):
  return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def target_velocity_world(s):
  c, sn = math.cos(s.heading), math.sin(s.heading)
  vx, vy = s.command[0], s.command[1]
  return (c * vx - sn * vy, sn * vx + c * vy)


def desired_foot_height(forward_command):
  """Swing foot clearance: 0.1 m up to 1 m/s, rising 0.1 m per m/s, capped at 0.3 m."""
  return min(0.3, max(0.1, 0.1 + 0.1 * (float(forward_command) - 1.0)))


def _deadband(x, width):
  return 0.0 if x < width else x


def _tracked(s):
  return s.pelvis_velocity if s.tracked_velocity is None else s.tracked_velocity


def x_velocity(s):
  if s.slow_down_free:
    v = _tracked(s)
    forward = math.cos(s.heading) * v[0] + math.sin(s.heading) * v[1]
    error = max(0.0, forward - max(float(s.command[0]), 0.0)) + max(0.0, -forward)
    return _deadband(error, s.deadbands.velocity)
  return _deadband(abs(_tracked(s)[0] - target_velocity_world(s)[0]), s.deadbands.velocity)


def y_velocity(s):
  return _deadband(abs(_tracked(s)[1] - target_velocity_world(s)[1]), s.deadbands.velocity)


def base_orientation(s):
  d = quaternion_distance(s.pelvis_quat, heading_quaternion(s.heading))
  return _deadband(d, s.deadbands.orientation)


def _foot_force_velocity(s, leg):
  # Swing: the foot should carry no force; stance: it should not move.
  c = s.swing_force[leg]
  return c * s.foot_force[leg] / FORCE_SCALE + (1.0 - c) * s.foot_speed[leg]


def left_foot_force_velocity(s):
  return _foot_force_velocity(s, 0)


def right_foot_force_velocity(s):
  return _foot_force_velocity(s, 1)


def _foot_height(s, leg):
  return s.swing_height[leg] * (desired_foot_height(s.command[0]) - s.foot_height[leg]) ** 2


def left_foot_height(s):
  return _foot_height(s, 0)


def right_foot_height(s):
  return _foot_height(s, 1)


def left_foot_orientation(s):
  return quaternion_distance(heading_quaternion(s.heading), s.foot_quat[0])


def right_foot_orientation(s):
  return quaternion_distance(heading_quaternion(s.heading), s.foot_quat[1])


def hip_action(s):
  return float(np.abs(s.action[HIP_ROLL_YAW]).sum())


def base_translational_acceleration(s):
  return math.hypot(s.pelvis_linacc[0], s.pelvis_linacc[1])


def base_rotational_velocity(s):
  return math.sqrt(float(np.dot(s.pelvis_angvel, s.pelvis_angvel)))


def action_change(s):
  if s.previous_action is None:
    return 0.0
  return float(np.abs(s.action - s.previous_action).sum()) / 10.0


def hip_torque(s):
  return float(np.abs(s.torque[HIP_ROLL_YAW]).sum()) / 4.0


@dataclasses.dataclass(frozen=True)
class Term:
  name: str
  cost: callable
  weight: float
  scale: float


TERMS = (
    Term("x_vel", x_velocity, 0.1, 2.0),
    Term("y_vel", y_velocity, 0.1, 2.0),
    Term("base_orientation", base_orientation, 0.1, 30.0),
    Term("l_foot_cost_forcevel", left_foot_force_velocity, 0.1, 1.0),
    Term("r_foot_cost_forcevel", right_foot_force_velocity, 0.1, 1.0),
    Term("l_foot_cost_pos", left_foot_height, 0.1, 40.0),
    Term("r_foot_cost_pos", right_foot_height, 0.1, 40.0),
    Term("l_foot_orientation", left_foot_orientation, 0.025, 20.0),
    Term("r_foot_orientation", right_foot_orientation, 0.025, 20.0),
    Term("action_penalty", hip_action, 0.1, 1.0),
    Term("base_transacc", base_translational_acceleration, 0.025, 1.0),
    Term("base_rotvel", base_rotational_velocity, 0.025, 2.0),
    Term("ctrl_penalty", action_change, 0.05, 8.0),
    Term("trq_penalty", hip_torque, 0.05, 0.075),
)


def with_kernels(spec, terms=TERMS):
  """`terms` with some weights and scales changed: {name: {"weight": w, "scale": s}}.

  A training choice (e.g. heavier velocity tracking); None keeps `terms`.
  """
  if spec is None:
    return terms
  if not isinstance(spec, dict):
    raise ValueError(f"reward kernels must be a dict {{term: {{'weight': w, 'scale': s}}}}, got {spec!r}")
  names = [t.name for t in terms]
  unknown = sorted(set(spec) - set(names))
  if unknown:
    raise ValueError(f"unknown reward term(s) {unknown}; allowed: {names}")
  changed = []
  for term in terms:
    change = spec.get(term.name, {})
    if not isinstance(change, dict) or set(change) - {"weight", "scale"}:
      raise ValueError(f"reward term {term.name!r}: give a dict with 'weight' and/or 'scale', "
                       f"got {change!r}")
    changed.append(dataclasses.replace(term, **{
        key: _non_negative(value, f"reward term {term.name!r}: {key}")
        for key, value in change.items()}))
  return tuple(changed)


def reward_terms(state, terms=TERMS):
  """Each term's contribution w exp(-s q), by name; the reward is their sum."""
  return {t.name: t.weight * math.exp(-t.scale * float(t.cost(state))) for t in terms}
