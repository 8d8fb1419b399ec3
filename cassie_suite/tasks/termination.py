"""When an episode ends in a fall (discount 0)."""
import numpy as np

MIN_PELVIS_HEIGHT = 0.6  # m above the ground beneath the pelvis


def pelvis_too_low(pelvis_height, threshold=MIN_PELVIS_HEIGHT):
  return bool(pelvis_height < threshold)


def non_foot_contact(contact_geoms, is_robot_non_foot, is_terrain):
  """The first non-foot robot geom touching a terrain geom, or None.

  contact_geoms: (ncon, 2) geom ids of the current contacts.
  is_robot_non_foot, is_terrain: boolean masks over all geoms of the model.
  """
  if len(contact_geoms) == 0:
    return None
  g1, g2 = contact_geoms[:, 0], contact_geoms[:, 1]
  hit1 = is_robot_non_foot[g1] & is_terrain[g2]
  hit2 = is_robot_non_foot[g2] & is_terrain[g1]
  if hit1.any():
    return int(g1[np.argmax(hit1)])
  if hit2.any():
    return int(g2[np.argmax(hit2)])
  return None
