"""The height-map observable: ground-truth terrain heights ahead of the robot.

A grid of 20 x 30 points over a rectangle 1.0 m wide (across the heading)
by 1.5 m long (along it), starting under the pelvis and reaching 1.5 m in
front of it, turned by the pelvis yaw only (not roll or pitch, so the map
stays level whatever the body does). Points are cell centres, 5 cm apart.

Value: terrain height (from the arena's `height_at`) minus `reference_z`,
which the task passes as the pelvis height, so flat ground under a standing
Cassie reads about -1 and a pit reads lower. Output shape (20, 30): axis 0
runs across the heading from the robot's right (-y) to its left (+y), axis 1
along it from near to far.
"""
import numpy as np

SHAPE = (20, 30)  # (across, along)
WIDTH = 1.0
LENGTH = 1.5
FORWARD_START = 0.0  # Along-heading distance of the rectangle's near side.


class HeightMap:
  """Samples `arena.height_at` on the rotated grid; the grid is built once."""

  def __init__(self, arena, shape=SHAPE, width=WIDTH, length=LENGTH,
               forward_start=FORWARD_START):
    self._arena = arena
    self.shape = tuple(shape)
    across = (np.arange(shape[0]) + 0.5) * (width / shape[0]) - width / 2
    along = forward_start + (np.arange(shape[1]) + 0.5) * (length / shape[1])
    lateral, forward = np.meshgrid(across, along, indexing="ij")
    self.local_points = np.stack([forward.ravel(), lateral.ravel()], -1)  # (n, 2) x, y
    # Points as complex numbers x + iy: rotating and shifting is then one
    # multiply and one add, and the result viewed as floats is the (n, 2)
    # array height_at takes, with no copy (a 2 x 2 matmul costs ~10 us here).
    self._local = forward.ravel() + 1j * lateral.ravel()

  def world_points(self, pelvis_xy, yaw):
    """The grid in world coordinates, (n, 2), for a pose."""
    shift = complex(pelvis_xy[0], pelvis_xy[1])
    world = self._local * complex(np.cos(yaw), np.sin(yaw)) + shift
    return world.view(np.float64).reshape(-1, 2)

  def __call__(self, pelvis_xy, yaw, reference_z):
    """Heights minus `reference_z`, shape `self.shape`."""
    return (self._arena.height_at(self.world_points(pelvis_xy, yaw)).reshape(self.shape)
            - reference_z)


def height_map(arena, pelvis_xy, yaw, reference_z):
  """20 x 30 terrain heights ahead of a pose, relative to `reference_z`.

  Caches a `HeightMap` on the arena, so only the first call builds the grid.
  """
  sampler = getattr(arena, "_height_map_sampler", None)
  if sampler is None:
    sampler = HeightMap(arena)
    arena._height_map_sampler = sampler  # pylint: disable=protected-access
  return sampler(pelvis_xy, yaw, reference_z)
