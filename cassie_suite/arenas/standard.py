"""Standard training terrains made of boxes (after Duan et al.): ridges, blocks, stairs.

Ground is a plane at z = 0 everywhere; features only rise above it, so the
plane is the surface wherever a feature is absent. Features lie ahead of the
start, from x = 2 m (the start at x = 0 and the first 2 m stay flat) to
x = 14 m (a 6 s episode at 1.5 m/s covers 9 m); hills are in hills.py. A
new layout is drawn from the episode's `random_state` on every
`regenerate`; difficulty d in [0, 1] scales heights linearly, with the
ranges and reasons in docs/design_history.md ("Terrain geometry, measured").
"""
import numpy as np

from cassie_suite.arenas import base
from cassie_suite.arenas import boxes

FEATURE_START_X = 2.0
FEATURE_END_X = 14.0
HALF_WIDTH = 5.0  # Lateral extent of ridges and stairs.
BOX_BOTTOM_Z = -0.2  # Boxes reach below the plane so no sliver shows under them.
PARK_Z = -0.15  # Centre of a parked box: hidden under the plane.

_GROUND_RGB = ([0.36, 0.42, 0.46], [0.31, 0.37, 0.41])
_BOX_RGBA = np.array([[0.72, 0.6, 0.42, 1.0], [0.62, 0.5, 0.34, 1.0]])


def _add_ground(mjcf_model):
  return boxes.add_ground(mjcf_model, "ground", 0.0, *_GROUND_RGB)


class _ProfileTerrain(base.TerrainArena):
  """Features that run across the path: a height profile along x.

  The profile is a list of contiguous intervals (edges, tops); every interval
  with a top above the ground is one full-width box.
  """

  _pool_size = 0

  def _build_terrain(self):
    self.ground = _add_ground(self.mjcf_model)
    park_x = np.linspace(FEATURE_START_X, FEATURE_END_X, self._pool_size)
    park = np.stack([park_x, np.zeros_like(park_x), np.full_like(park_x, PARK_Z)], -1)
    rgba = _BOX_RGBA[np.arange(self._pool_size) % 2]
    self._pool = boxes.BoxPool(self.mjcf_model, "terrain_box", self._pool_size, park, rgba)
    self._set_profile(*self._profile(np.random.RandomState(self._build_seed)))
    self._pool.set_mjcf(*self._box_layout())

  def _regenerate(self, physics, random_state):
    self._set_profile(*self._profile(random_state))
    self._pool.set(physics, *self._box_layout())
    boxes.refit_world_bvh(physics)

  def _profile(self, random_state):
    """Returns (edges (n+1,), tops (n,)) for the current difficulty."""
    raise NotImplementedError

  def _set_profile(self, edges, tops):
    self._edges = np.asarray(edges, dtype=float)
    self._tops = np.asarray(tops, dtype=float)
    self._padded_tops = np.concatenate([[0.0], np.maximum(self._tops, 0.0), [0.0]])

  def _box_layout(self):
    raised = np.flatnonzero(self._tops > 0)
    if len(raised) > self._pool_size:
      raise ValueError("profile needs more boxes than the pool holds")
    lo, hi = self._edges[raised], self._edges[raised + 1]
    centers = np.stack([(lo + hi) / 2, np.zeros_like(lo),
                        (self._tops[raised] + BOX_BOTTOM_Z) / 2], -1)
    halves = np.stack([(hi - lo) / 2, np.full_like(lo, HALF_WIDTH),
                       (self._tops[raised] - BOX_BOTTOM_Z) / 2], -1)
    return centers, halves

  @property
  def profile(self):
    """(edges, tops): the current profile along x (copies)."""
    return self._edges.copy(), self._tops.copy()

  def height_at(self, xy):
    xy = np.asarray(xy, dtype=float)
    x, y = xy[..., 0], xy[..., 1]
    # Intervals padded with flat ground on both sides, so every index is valid.
    z = self._padded_tops[np.searchsorted(self._edges, x, side="right")]
    return np.where(np.abs(y) <= HALF_WIDTH, z, 0.0)


class Ridges(_ProfileTerrain):
  """Bars across the path: height U[0.5, 1] x (0.05 + 0.20 d) m.

  Bars are U[0.2, 0.6] m deep with U[1.0, 2.0] m of flat ground between.
  """

  terrain_name = "ridges"
  _pool_size = 12

  @staticmethod
  def max_height(difficulty):
    return 0.05 + 0.20 * difficulty

  def _profile(self, random_state):
    h = self.max_height(self.difficulty)
    edges = [FEATURE_START_X]
    tops = []
    x = FEATURE_START_X + random_state.uniform(0.0, 1.0)
    while True:
      depth = random_state.uniform(0.2, 0.6)
      height = random_state.uniform(0.5, 1.0) * h
      if x + depth > FEATURE_END_X or len(tops) // 2 >= self._pool_size:
        break
      edges += [x, x + depth]
      tops += [0.0, height]
      x += depth + random_state.uniform(1.0, 2.0)
    edges.append(FEATURE_END_X)
    tops.append(0.0)
    return edges, tops


class Stairs(_ProfileTerrain):
  """Flights up, a landing, flights down, flat ground; repeated.

  Rise U[0.8, 1] x (0.04 + 0.16 d) m, run U[0.25, 0.40] m, 3 to 3 + round(5 d)
  risers per flight, landing U[0.6, 1.5] m, U[1.0, 2.0] m flat between.
  """

  terrain_name = "stairs"
  _pool_size = 48  # Every box is at least one 0.25 m run: 12 m / 0.25 m.

  @staticmethod
  def max_rise(difficulty):
    return 0.04 + 0.16 * difficulty

  def _flight(self, random_state, x):
    """Intervals (starts, ends, tops) of one up-landing-down cluster from x."""
    d = self.difficulty
    n = random_state.randint(3, 4 + int(round(5 * d)))
    rises = random_state.uniform(0.8, 1.0, n) * self.max_rise(d)
    runs = random_state.uniform(0.25, 0.40, 2 * (n - 1))
    landing = random_state.uniform(0.6, 1.5)
    # Up: n - 1 treads and the landing; down: the same risers in reverse.
    levels = np.cumsum(rises)
    tops = np.concatenate([levels[:-1], [levels[-1]], levels[-2::-1]])
    lengths = np.concatenate([runs[:n - 1], [landing], runs[n - 1:]])
    ends = x + np.cumsum(lengths)
    return ends - lengths, ends, tops

  def _profile(self, random_state):
    edges = [FEATURE_START_X]
    tops = []
    x = FEATURE_START_X + random_state.uniform(0.0, 1.0)
    while True:
      starts, ends, levels = self._flight(random_state, x)
      if ends[-1] > FEATURE_END_X:
        break
      tops.append(0.0)  # Flat ground up to the first riser.
      edges += list(starts) + [ends[-1]]
      tops += list(levels)
      x = ends[-1] + random_state.uniform(1.0, 2.0)
    # Drop the final edge if it coincides with the end, then close with flat.
    if edges[-1] < FEATURE_END_X:
      edges.append(FEATURE_END_X)
      tops.append(0.0)
    return edges, tops


class Blocks(base.TerrainArena):
  """A grid of 0.6 m square blocks, each U[0, 0.05 + 0.20 d] m high."""

  terrain_name = "blocks"
  PITCH = 0.6
  ROWS = 10  # Across y: |y| <= 3 m.
  COLS = 20  # Along x: 2 m to 14 m.

  @staticmethod
  def max_height(difficulty):
    return 0.05 + 0.20 * difficulty

  def _build_terrain(self):
    self.ground = _add_ground(self.mjcf_model)
    self._x0 = FEATURE_START_X
    self._y0 = -self.ROWS * self.PITCH / 2
    col, row = np.meshgrid(np.arange(self.COLS), np.arange(self.ROWS), indexing="ij")
    self._cx = (self._x0 + (col.ravel() + 0.5) * self.PITCH)
    self._cy = (self._y0 + (row.ravel() + 0.5) * self.PITCH)
    park = np.stack([self._cx, self._cy, np.full_like(self._cx, PARK_Z)], -1)
    rgba = _BOX_RGBA[(col + row).ravel() % 2]
    self._pool = boxes.BoxPool(self.mjcf_model, "terrain_box", self.COLS * self.ROWS, park, rgba)
    self._draw(np.random.RandomState(self._build_seed))
    self._pool.set_mjcf(*self._box_layout())

  def _draw(self, random_state):
    self._heights = random_state.uniform(
        0.0, self.max_height(self.difficulty), (self.COLS, self.ROWS))
    self._padded_heights = np.pad(self._heights, 1).ravel()

  def _regenerate(self, physics, random_state):
    self._draw(random_state)
    self._pool.set(physics, *self._box_layout())
    boxes.refit_world_bvh(physics)

  def _box_layout(self):
    top = self._heights.ravel()
    centers = np.stack([self._cx, self._cy, (top + BOX_BOTTOM_Z) / 2], -1)
    halves = np.stack([np.full_like(top, self.PITCH / 2), np.full_like(top, self.PITCH / 2),
                       (top - BOX_BOTTOM_Z) / 2], -1)
    return centers, halves

  @property
  def heights(self):
    """Block tops (COLS along x, ROWS along y), metres (a copy)."""
    return self._heights.copy()

  def height_at(self, xy):
    xy = np.asarray(xy, dtype=float)
    # Grid coordinates shifted by one so the ground ring around the blocks
    # (index 0 and the last) catches every point off the grid.
    u = (xy[..., 0] - self._x0) * (1 / self.PITCH) + 1
    v = (xy[..., 1] - self._y0) * (1 / self.PITCH) + 1
    i = np.minimum(np.maximum(u, 0.0), self.COLS + 1).astype(np.intp)
    j = np.minimum(np.maximum(v, 0.0), self.ROWS + 1).astype(np.intp)
    return self._padded_heights[i * (self.ROWS + 2) + j]
