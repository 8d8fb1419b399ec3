"""Left <-> right mirror maps for Cassie as signed permutations.

A mirror map is a pair (perm, sign): the mirrored vector is x[perm] * sign.
The sagittal plane (world y -> -y) swaps the legs, negates hip roll and hip
yaw, and reflects the pelvis orientation: quaternion (w, x, y, z) ->
(w, -x, y, -z), angular velocity (wx, wy, wz) -> (-wx, wy, -wz).
"""
import numpy as np

# Per leg (hip roll, hip yaw, hip pitch, knee, foot): roll and yaw flip sign.
_MOTOR_SIGN = np.array([-1, -1, 1, 1, 1], dtype=float)


def _swap_legs(n_per_leg, sign_per_leg):
  perm = np.concatenate([np.arange(n_per_leg) + n_per_leg, np.arange(n_per_leg)])
  sign = np.concatenate([sign_per_leg, sign_per_leg])
  return perm, sign


def action_mirror():
  """Mirror of the 10 motor targets (left 0-4, right 5-9)."""
  return _swap_legs(5, _MOTOR_SIGN)


def robot_state_mirror():
  """Mirror of the 35-value robot state (layout in `Cassie.robot_state`)."""
  perm = [0, 1, 2, 3, 4, 5, 6]
  sign = [1, -1, 1, -1, -1, 1, -1]
  motor_perm, motor_sign = _swap_legs(5, _MOTOR_SIGN)
  for start in (7, 17):  # motor positions, then motor velocities
    perm += list(start + motor_perm)
    sign += list(motor_sign)
  for start in (27, 31):  # shin/tarsus positions, then velocities: swap pairs
    perm += [start + 2, start + 3, start, start + 1]
    sign += [1, 1, 1, 1]
  return np.array(perm), np.array(sign, dtype=float)


def velocity_mirror():
  """Mirror of a (forward, left, up) velocity: the sideways part flips."""
  return np.array([0, 1, 2]), np.array([1.0, -1.0, 1.0])


def concatenate(maps):
  """Joins per-part mirror maps into one over the concatenated vector."""
  perms, signs, offset = [], [], 0
  for perm, sign in maps:
    perms.append(np.asarray(perm) + offset)
    signs.append(np.asarray(sign, dtype=float))
    offset += len(perm)
  return np.concatenate(perms), np.concatenate(signs)


def apply(mirror_map, x):
  perm, sign = mirror_map
  return np.asarray(x)[..., perm] * sign
