"""Privileged state: what the simulator knows and the robot does not.

An asymmetric actor-critic's critic reads it in training (the world's
`privileged_observations` option); the actor, and so every controller, does
not. It says where the obstacle is and how the robot stands to it, which the
height map only shows as a picture and the critic would otherwise have to
learn to read before its values can tell a good step near the edge from a bad
one.
"""
import numpy as np

NAME = "privileged"
KINDS = ("slope", "dropoff", "gap", "bridge")
# Distances along the walk are clipped: beyond a few metres the obstacle's
# exact distance says nothing about the next steps' value.
_REACH = 5.0
_HEIGHT_CLIP = 3.0

# [0] near edge x - pelvis x, [1] far edge x - pelvis x, [2] pelvis y from the
# walkway's centre line, [3] walkway half width, [4:8] obstacle kind one-hot,
# [8] difficulty, [9] pelvis height above the terrain under it, [10, 11]
# left and right foot heights above the terrain under them.
SIZE = 12
_LATERAL, _LEFT_FOOT, _RIGHT_FOOT = 2, 10, 11


def observation(geometry, difficulty, pelvis, feet, height_at):
  """The privileged vector.

  Args:
    geometry: the arena's `ApparatusGeometry`, or None off an apparatus (the
      distances and the kind are then 0).
    difficulty: the arena's difficulty in [0, 1].
    pelvis: world position of the pelvis (3,).
    feet: world positions of the feet, (2, 3), left then right.
    height_at: the arena's support height at world points (..., 2).
  """
  out = np.zeros(SIZE)
  pelvis, feet = np.asarray(pelvis, float), np.asarray(feet, float)
  if geometry is not None:
    out[0] = geometry.near_edge_x - pelvis[0]
    out[1] = geometry.far_edge_x - pelvis[0]
    if geometry.bridge_y is None:
      centre, half_width = 0.0, geometry.half_width
    else:
      centre, half_width = sum(geometry.bridge_y) / 2, abs(geometry.bridge_y[1] - geometry.bridge_y[0]) / 2
    out[2], out[3] = pelvis[1] - centre, half_width
    if geometry.terrain in KINDS:
      out[4 + KINDS.index(geometry.terrain)] = 1.0
  out[:2] = np.clip(out[:2], -_REACH, _REACH)
  out[8] = difficulty
  ground = np.asarray(height_at(np.vstack([pelvis[:2], feet[:, :2]])), float)
  out[9:12] = np.clip(np.r_[pelvis[2], feet[:, 2]] - ground, -_HEIGHT_CLIP, _HEIGHT_CLIP)
  return out


def mirror():
  """(perm, sign) mirroring the vector: the sideways offset flips and the feet swap."""
  perm = np.arange(SIZE)
  perm[[_LEFT_FOOT, _RIGHT_FOOT]] = [_RIGHT_FOOT, _LEFT_FOOT]
  sign = np.ones(SIZE)
  sign[_LATERAL] = -1.0
  return perm, sign
