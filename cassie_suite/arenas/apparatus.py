"""The four infant test apparatus: slope, drop-off, gap and bridge.

All four share one layout along +x (metres, world frame):

  x = -4.0 ........ 3.5 ............................ 15.0
      approach (z=0) | obstacle | landing / far platform

The robot starts near x = 0, 3.5 m from the near edge (the far end of the
study's 3-3.5 m start distances), facing +x. Platforms are 5 m wide
(|y| <= 2.5: ten times the study's largest lateral start offset); around and
below them is a pit whose floor is 2 m down, so a step off any edge is a
fall. Every surface is a box, so edges are exact.
Difficulty d in [0, 1] sets the study's quantity linearly (see the `*_of`
functions); the other dimensions are fixed.
"""
import numpy as np

from cassie_suite.arenas import base
from cassie_suite.arenas import boxes

NEAR_EDGE_X = 3.5
APPROACH_START_X = -4.0
END_X = 15.0
HALF_WIDTH = 2.5
PIT_FLOOR_Z = -2.0
APPROACH_Z = 0.0

SLOPE_LENGTH = 1.5  # Along the surface.
SLOPE_MAX_DEG = 90.0
DROPOFF_MAX = 1.5
GAP_MAX = 1.0
BRIDGE_LENGTH = 1.5
BRIDGE_WIDEST = 1.02
BRIDGE_NARROWING = 1.0
BRIDGE_THICKNESS = 0.3
SLOPE_THICKNESS = 0.5
# 2 mm narrower than the platforms, so that its sides do not share (and
# flicker through) the approach platform's sides in pictures.
SLOPE_HALF_WIDTH = HALF_WIDTH - 0.002

_PLATFORM_RGBA = (0.62, 0.55, 0.45, 1.0)
_OBSTACLE_RGBA = (0.78, 0.62, 0.36, 1.0)


def slope_angle_deg(difficulty):
  return SLOPE_MAX_DEG * base.check_difficulty(difficulty)


def dropoff_height(difficulty):
  return DROPOFF_MAX * base.check_difficulty(difficulty)


def gap_width(difficulty):
  return GAP_MAX * base.check_difficulty(difficulty)


def bridge_width(difficulty):
  return BRIDGE_WIDEST - BRIDGE_NARROWING * base.check_difficulty(difficulty)


def _slab(x_lo, x_hi, z_top, z_bottom=PIT_FLOOR_Z, y_lo=-HALF_WIDTH, y_hi=HALF_WIDTH):
  """(centre, half size) of an axis-aligned box."""
  lo = np.array([x_lo, y_lo, z_bottom])
  hi = np.array([x_hi, y_hi, z_top])
  return (lo + hi) / 2, (hi - lo) / 2


class _Apparatus(base.TerrainArena):
  """Approach platform, pit floor and a few boxes set by the difficulty."""

  _is_obstacle = ()  # One entry per box: drawn in the obstacle's colour?

  def _build_terrain(self):
    self.pit_floor = boxes.add_ground(self.mjcf_model, "pit_floor", PIT_FLOOR_Z,
                                      rgb1=[0.18, 0.2, 0.24], rgb2=[0.14, 0.16, 0.2])
    self.mjcf_model.asset.add(
        "texture", name="boards", type="2d", builtin="checker", width=64, height=64,
        rgb1=[1, 1, 1], rgb2=[0.88, 0.88, 0.88])
    self.mjcf_model.asset.add("material", name="boards", texture="boards",
                              texrepeat=[2, 2], texuniform=True)
    rgba = [_OBSTACLE_RGBA if part else _PLATFORM_RGBA for part in self._is_obstacle]
    count = len(self._is_obstacle)
    park = [[NEAR_EDGE_X, 0.0, PIT_FLOOR_Z - 1.0]] * count
    self._pool = boxes.BoxPool(self.mjcf_model, "terrain_box", count, park, rgba,
                               material="boards")
    self._pool.set_mjcf(*self._layout())

  def _regenerate(self, physics, random_state):
    del random_state  # The apparatus is fixed by its difficulty.
    self._pool.set(physics, *self._layout())
    boxes.refit_world_bvh(physics)

  @property
  def box_geoms(self):
    """The MJCF box geoms: approach first, then the obstacle's, in build order."""
    return tuple(self._pool.geoms)

  def _layout(self):
    """Returns (centres, half sizes[, quats]) of the boxes at this difficulty."""
    raise NotImplementedError

  def _geometry(self, parameter, far_edge_x, landing_height, bridge_y=None):
    return base.ApparatusGeometry(
        terrain=self.terrain_name, difficulty=self.difficulty, parameter=float(parameter),
        near_edge_x=NEAR_EDGE_X, far_edge_x=float(far_edge_x),
        landing_height=float(landing_height),
        approach_height=APPROACH_Z, approach_start_x=APPROACH_START_X, end_x=END_X,
        half_width=HALF_WIDTH, pit_floor_z=PIT_FLOOR_Z, bridge_y=bridge_y)

  @staticmethod
  def _split(xy):
    xy = np.asarray(xy, dtype=float)
    x, y = xy[..., 0], xy[..., 1]
    on = (x >= APPROACH_START_X) & (x <= END_X) & (np.abs(y) <= HALF_WIDTH)
    return x, y, on


class Slope(_Apparatus):
  """A downward slope 1.5 m long at 90 deg x d from the near edge."""

  terrain_name = "slope"
  _is_obstacle = (False, False, True)  # Approach, landing, board.

  def _angle(self):
    return np.radians(slope_angle_deg(self.difficulty))

  def _foot(self):
    a = self._angle()
    return NEAR_EDGE_X + SLOPE_LENGTH * np.cos(a), APPROACH_Z - SLOPE_LENGTH * np.sin(a)

  @property
  def board(self):
    """The sloped board's MJCF geom."""
    return self._pool.geoms[2]

  def _layout(self):
    a = self._angle()
    foot_x, foot_z = self._foot()
    approach = _slab(APPROACH_START_X, NEAR_EDGE_X, APPROACH_Z)
    landing = _slab(foot_x, END_X, foot_z)
    centers, halves = [approach[0], landing[0]], [approach[1], landing[1]]
    quats = [[1, 0, 0, 0], [1, 0, 0, 0]]
    if foot_x - NEAR_EDGE_X < 1e-9:
      # At 90 deg the slope is the approach platform's wall (the highest
      # drop-off); an upright board would lie inside the platform, sharing
      # its top face, so it is parked out of sight instead.
      return centers, halves, quats
    # The board's top face runs from the near edge to the foot; its centre sits
    # half a thickness below the middle of that face, along the face normal.
    direction = np.array([np.cos(a), 0.0, -np.sin(a)])
    normal = np.array([np.sin(a), 0.0, np.cos(a)])
    top_middle = np.array([NEAR_EDGE_X, 0.0, APPROACH_Z]) + direction * SLOPE_LENGTH / 2
    centers.append(top_middle - normal * SLOPE_THICKNESS / 2)
    halves.append([SLOPE_LENGTH / 2, SLOPE_HALF_WIDTH, SLOPE_THICKNESS / 2])
    quats.append(boxes.quat_about_y(a))
    return centers, halves, quats

  @property
  def geometry(self):
    foot_x, foot_z = self._foot()
    return self._geometry(slope_angle_deg(self.difficulty), foot_x, foot_z)

  def height_at(self, xy):
    x, y, on = self._split(xy)
    foot_x, foot_z = self._foot()
    # tan(90 deg) is finite in floating point and the sloped interval is then
    # empty, so no special case is needed.
    sloped = APPROACH_Z - (x - NEAR_EDGE_X) * np.tan(self._angle())
    on_board = np.abs(y) <= SLOPE_HALF_WIDTH
    z = np.where(x <= NEAR_EDGE_X, APPROACH_Z,
                 np.where(x < foot_x, np.where(on_board, sloped, PIT_FLOOR_Z), foot_z))
    return np.where(on, z, PIT_FLOOR_Z)


class Dropoff(_Apparatus):
  """A step down of 1.5 m x d at the near edge onto a flat landing."""

  terrain_name = "dropoff"
  _is_obstacle = (False, True)

  def _landing_z(self):
    return APPROACH_Z - dropoff_height(self.difficulty)

  def _layout(self):
    # At d = 0 the landing is flush with the approach: two boxes side by side.
    approach = _slab(APPROACH_START_X, NEAR_EDGE_X, APPROACH_Z)
    landing = _slab(NEAR_EDGE_X, END_X, self._landing_z())
    return [approach[0], landing[0]], [approach[1], landing[1]]

  @property
  def geometry(self):
    return self._geometry(dropoff_height(self.difficulty), NEAR_EDGE_X, self._landing_z())

  def height_at(self, xy):
    x, _, on = self._split(xy)
    z = np.where(x <= NEAR_EDGE_X, APPROACH_Z, self._landing_z())
    return np.where(on, z, PIT_FLOOR_Z)


class Gap(_Apparatus):
  """A gap 1.0 m x d wide at the near edge; far side at the approach height."""

  terrain_name = "gap"
  _is_obstacle = (False, False)

  def _far_x(self):
    return NEAR_EDGE_X + gap_width(self.difficulty)

  def _layout(self):
    # At d = 0 the far platform abuts the approach: no zero-width box exists.
    approach = _slab(APPROACH_START_X, NEAR_EDGE_X, APPROACH_Z)
    far = _slab(self._far_x(), END_X, APPROACH_Z)
    return [approach[0], far[0]], [approach[1], far[1]]

  @property
  def geometry(self):
    return self._geometry(gap_width(self.difficulty), self._far_x(), APPROACH_Z)

  def height_at(self, xy):
    x, _, on = self._split(xy)
    in_gap = (x > NEAR_EDGE_X) & (x < self._far_x())
    return np.where(on & ~in_gap, APPROACH_Z, PIT_FLOOR_Z)


class Bridge(_Apparatus):
  """A walkway (1.02 - 1.0 x d) m wide and 1.5 m long across a 1.5 m pit."""

  terrain_name = "bridge"
  _is_obstacle = (False, True, False)

  def _half_width(self):
    return bridge_width(self.difficulty) / 2

  def _layout(self):
    far_x = NEAR_EDGE_X + BRIDGE_LENGTH
    w = self._half_width()
    approach = _slab(APPROACH_START_X, NEAR_EDGE_X, APPROACH_Z)
    walkway = _slab(NEAR_EDGE_X, far_x, APPROACH_Z, APPROACH_Z - BRIDGE_THICKNESS, -w, w)
    far = _slab(far_x, END_X, APPROACH_Z)
    return [approach[0], walkway[0], far[0]], [approach[1], walkway[1], far[1]]

  @property
  def geometry(self):
    w = self._half_width()
    return self._geometry(bridge_width(self.difficulty), NEAR_EDGE_X + BRIDGE_LENGTH,
                          APPROACH_Z, bridge_y=(-float(w), float(w)))

  def height_at(self, xy):
    x, y, on = self._split(xy)
    in_pit = (x > NEAR_EDGE_X) & (x < NEAR_EDGE_X + BRIDGE_LENGTH) & (
        np.abs(y) > self._half_width())
    return np.where(on & ~in_pit, APPROACH_Z, PIT_FLOOR_Z)
