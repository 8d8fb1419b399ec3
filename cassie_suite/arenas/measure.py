"""Measuring a compiled arena with ray casts, as a person with a tape would.

Used by the tests and tools/terrain_geometry_table.py to check the built
geometry against the study's maps. Rays see terrain only (visual group 0;
the walker's geoms are in group 1). Only the near edge's
nominal place (where to stand) is taken from the arena; every reported
figure comes from where rays hit. Call `physics.forward()` after a
`regenerate` and before measuring.
"""
import mujoco
import numpy as np

from cassie_suite.arenas import apparatus
from cassie_suite.arenas import base

TERRAIN_GROUPS = np.zeros(6, dtype=np.uint8)
TERRAIN_GROUPS[base.TERRAIN_GEOM_GROUP] = 1
_SCAN_STEP = 0.001  # 1 mm between neighbouring rays in a scan.
_PIT_DEPTH = 0.5  # A hit this far below the approach is in a pit.


def cast(physics, origins, direction):
  """Hit points (n, 3) and geom ids (n,) of rays from `origins` along `direction`.

  Misses give NaN points and geom id -1.
  """
  model, data = physics.model.ptr, physics.data.ptr
  origins = np.asarray(origins, dtype=float).reshape(-1, 3)
  direction = np.asarray(direction, dtype=float)
  direction = direction / np.linalg.norm(direction)
  points = np.full(origins.shape, np.nan)
  ids = np.full(len(origins), -1, dtype=int)
  geomid = np.zeros(1, dtype=np.int32)
  for i, origin in enumerate(origins):
    dist = mujoco.mj_ray(model, data, origin, direction, TERRAIN_GROUPS, 1, -1, geomid)
    if dist >= 0:
      points[i] = origin + dist * direction
      ids[i] = geomid[0]
  return points, ids


def surface_z(physics, xy, top=10.0):
  """Height of the first terrain surface below `top` at each (x, y) (vertical rays)."""
  xy = np.asarray(xy, dtype=float).reshape(-1, 2)
  origins = np.concatenate([xy, np.full((len(xy), 1), top)], axis=1)
  return cast(physics, origins, [0, 0, -1])[0][:, 2]


def _scan_x(physics, x_lo, x_hi, y, step=_SCAN_STEP):
  x = np.arange(x_lo, x_hi, step)
  xy = np.stack([x, np.full_like(x, y)], -1)
  origins = np.concatenate([xy, np.full((len(x), 1), 10.0)], axis=1)
  points, ids = cast(physics, origins, [0, 0, -1])
  return x, points[:, 2], ids


def _opening(physics, x_lo, x_hi, y, z_top):
  """(near wall x, far wall x, floor z) of a pit crossing y, or None.

  A vertical scan finds the pit; horizontal rays 2 cm below the rim, from
  inside it, then find both walls exactly.
  """
  x, z, _ = _scan_x(physics, x_lo, x_hi, y)
  inside = x[z < z_top - _PIT_DEPTH]
  if not len(inside):
    return None
  middle = (inside.min() + inside.max()) / 2
  origin = [middle, y, z_top - 0.02]
  back = cast(physics, [origin], [-1, 0, 0])[0][0, 0]
  ahead = cast(physics, [origin], [1, 0, 0])[0][0, 0]
  floor = surface_z(physics, [[middle, y]])[0]
  return back, ahead, floor


def approach_and_landing(physics, y=0.0, near_x=apparatus.NEAR_EDGE_X):
  """Surface heights 1 m before the near edge and 6 m past it."""
  z = surface_z(physics, [[near_x - 1.0, y], [near_x + 6.0, y]])
  return z[0], z[1]


def measure_slope(physics, board_geom_id, y=0.0, near_x=apparatus.NEAR_EDGE_X):
  """Angle (deg), length along the surface (m), top edge x and foot of a slope.

  Rays go down and back at 45 deg, which meets any face from flat to
  vertical. Hits strictly between the approach and landing heights are on
  the slope; a total-least-squares line through them gives the angle, and
  its crossings of the two levels give the edges. A flat slope (d = 0) has
  no such hits: then the board's top is scanned and its extent reported.
  """
  z_top, z_land = approach_and_landing(physics, y, near_x)
  drop = z_top - z_land
  if drop < 0.005:
    x, _, ids = _scan_x(physics, near_x - 0.2, near_x + 1.8, y, step=0.0005)
    on_board = x[ids == board_geom_id]
    return dict(angle_deg=0.0, length=on_board.max() - on_board.min(),
                top_x=on_board.min(), foot_x=on_board.max(), drop=drop)
  xo = np.arange(near_x + 1.0, near_x + 7.0, _SCAN_STEP)
  origins = np.stack([xo, np.full_like(xo, y), np.full_like(xo, z_top + 2.0)], -1)
  points, _ = cast(physics, origins, [-1, 0, -1])
  keep = (points[:, 2] < z_top - 0.01) & (points[:, 2] > z_land + 0.01)
  p = points[keep][:, [0, 2]]
  center = p.mean(axis=0)
  direction = np.linalg.svd(p - center)[2][0]
  if direction[1] > 0:
    direction = -direction  # Point down the slope.
  angle = np.degrees(np.arctan2(-direction[1], abs(direction[0])))
  top = center + direction * (z_top - center[1]) / direction[1]
  foot = center + direction * (z_land - center[1]) / direction[1]
  return dict(angle_deg=angle, length=float(np.linalg.norm(foot - top)), top_x=top[0],
              foot_x=foot[0], drop=drop)


def measure_dropoff(physics, y=0.0, near_x=apparatus.NEAR_EDGE_X):
  """Drop height (m) and the edge's x (None when there is no step)."""
  z_top, z_land = approach_and_landing(physics, y, near_x)
  drop = z_top - z_land
  edge = None
  if drop > 0.01:
    origin = [near_x + 2.0, y, z_top - drop / 2]
    edge = cast(physics, [origin], [-1, 0, 0])[0][0, 0]
  return dict(drop=drop, edge_x=edge)


def measure_gap(physics, y=0.0, near_x=apparatus.NEAR_EDGE_X):
  """Width, depth, near and far edge x, and the far side's height of a gap."""
  z_top, _ = approach_and_landing(physics, y, near_x)
  opening = _opening(physics, near_x - 0.3, near_x + 1.3, y, z_top)
  if opening is None:
    return dict(width=0.0, depth=None, near_x=None, far_x=None, far_z=z_top)
  back, ahead, floor = opening
  far_z = surface_z(physics, [[ahead + 0.5, y]])[0]
  return dict(width=ahead - back, depth=z_top - floor, near_x=back, far_x=ahead,
              far_z=far_z)


def measure_bridge(physics, near_x=apparatus.NEAR_EDGE_X):
  """Walkway width (mean and spread along it), length, pit depth and extent."""
  z_top, _ = approach_and_landing(physics, 0.0, near_x)
  xs = near_x + np.array([0.1, 0.4, 0.75, 1.1, 1.4])
  z = z_top - 0.01
  left = cast(physics, [[x, 4.5, z] for x in xs], [0, -1, 0])[0][:, 1]
  right = cast(physics, [[x, -4.5, z] for x in xs], [0, 1, 0])[0][:, 1]
  widths = left - right
  beside = left.max() + 0.5
  back, ahead, floor = _opening(physics, near_x - 0.3, near_x + 1.8, beside, z_top)
  # The walkway must carry the approach level across the whole pit.
  xc = np.arange(back + 0.001, ahead, 0.01)
  centre = (left.mean() + right.mean()) / 2
  along = surface_z(physics, np.stack([xc, np.full_like(xc, centre)], -1))
  mid = (back + ahead) / 2
  sides = surface_z(physics, [[mid, left.max() + 1.5], [mid, right.min() - 1.5]])
  return dict(width=widths.mean(), width_spread=np.ptp(widths), length=ahead - back,
              near_x=back, far_x=ahead, spans=bool(np.all(np.abs(along - z_top) < 1e-9)),
              depth=z_top - floor, pit_sides_deep=bool(np.all(z_top - sides >= 1.5)),
              y_right=right.mean(), y_left=left.mean())
