"""What counts as a fall, and as a stumble: defined once, for training and protocols.

A fall (the episode ends, discount 0) is the pelvis low, or a part of the
upper body (pelvis, hips, thighs: `Cassie.fall_geoms`) touching the terrain.
A lower-leg part other than the foot (shin, tarsus, heel spring, plantar
rod: `Cassie.stumble_geoms`) touching the terrain is a stumble, as infant
researchers code a trip: it is recorded, never a fall by itself. The
framework the study builds on ends episodes on pelvis height alone and lets
its lower legs collide with the ground as ordinary contacts.
"""
import math

import numpy as np

MIN_PELVIS_HEIGHT = 0.6  # m above the ground beneath the pelvis
# Crossing a test apparatus (the protocols' success, also counted in
# training): the pelvis this far beyond the obstacle's far edge, upright.
SUCCESS_DISTANCE = 1.0  # m
MAX_TILT_DEG = 30.0  # pelvis z axis within this of vertical


def up_z(quaternion):
  """The world z component of the body z axis of a (w, x, y, z) quaternion:
  the cosine of the body's tilt from vertical."""
  _, x, y, _ = quaternion
  return float(1.0 - 2.0 * (x * x + y * y))


def upright(pelvis_up_z, max_tilt_deg=MAX_TILT_DEG):
  """Whether the pelvis z axis (its world z component) is within the tilt."""
  return bool(pelvis_up_z >= math.cos(math.radians(max_tilt_deg)))


def beyond_far_edge(pelvis_x, far_edge_x, distance=SUCCESS_DISTANCE):
  return bool(pelvis_x >= far_edge_x + distance)


def pelvis_too_low(pelvis_height, threshold=MIN_PELVIS_HEIGHT):
  return bool(pelvis_height < threshold)


def touching(contact_geoms, is_part, is_terrain):
  """The first geom of a robot part (a mask) touching a terrain geom, or None.

  contact_geoms: (ncon, 2) geom ids of the current contacts.
  is_part, is_terrain: boolean masks over all geoms of the model.
  """
  if len(contact_geoms) == 0:
    return None
  g1, g2 = contact_geoms[:, 0], contact_geoms[:, 1]
  hit1 = is_part[g1] & is_terrain[g2]
  hit2 = is_part[g2] & is_terrain[g1]
  if hit1.any():
    return int(g1[np.argmax(hit1)])
  if hit2.any():
    return int(g2[np.argmax(hit2)])
  return None
