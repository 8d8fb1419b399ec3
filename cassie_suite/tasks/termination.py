"""When an episode ends in a fall (discount 0)."""
import numpy as np

MIN_PELVIS_HEIGHT = 0.6  # m above the ground beneath the pelvis


def pelvis_too_low(pelvis_height, threshold=MIN_PELVIS_HEIGHT):
  return bool(pelvis_height < threshold)


def non_foot_contact(contact_geoms, is_robot_non_foot, is_terrain):
  """True if any contact joins a non-foot robot geom and a terrain geom.

  contact_geoms: (ncon, 2) geom ids of the current contacts.
  is_robot_non_foot, is_terrain: boolean masks over all geoms of the model.
  """
  if len(contact_geoms) == 0:
    return False
  g1, g2 = contact_geoms[:, 0], contact_geoms[:, 1]
  hit = (is_robot_non_foot[g1] & is_terrain[g2]) | (is_robot_non_foot[g2] & is_terrain[g1])
  return bool(np.any(hit))
