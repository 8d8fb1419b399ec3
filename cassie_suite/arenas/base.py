"""The contract every terrain arena keeps.

An arena owns the ground and is the one place that knows its geometry:
`height_at` is the ground truth of the support surface, used by the tasks
(height map, pelvis height), the protocols (edges, regions) and the tests.
Per-episode changes (a new random terrain, a new difficulty) go through
`regenerate`, which edits the compiled model in place: no MJCF recompile.
"""
import dataclasses
from typing import Optional, Tuple

import numpy as np
from dm_control import composer

# Terrain geoms live in visual group 0 and collide with the robot (contype 1,
# conaffinity 1); the walker's geoms are in group 1, so a ray cast
# restricted to group 0 sees only terrain.
TERRAIN_GEOM_GROUP = 0


def check_difficulty(difficulty):
  """Returns `difficulty` as a float, or raises ValueError if not in [0, 1]."""
  d = float(difficulty)
  if not np.isfinite(d) or d < 0.0 or d > 1.0:
    raise ValueError(f"difficulty must be a number in [0, 1], got {difficulty!r}")
  return d


@dataclasses.dataclass(frozen=True)
class ApparatusGeometry:
  """Where a test apparatus is, for this episode (metres, world frame).

  The robot walks along +x. The approach is flat at `approach_height` from
  `approach_start_x` to `near_edge_x`; the obstacle occupies
  [`near_edge_x`, `far_edge_x`] along x (zero length for a drop-off); beyond it
  the landing is flat at `landing_height` up to `end_x`. Everything outside
  the platforms (|y| > `half_width`, or beyond the x range) is a pit with its
  floor at `pit_floor_z`.
  """
  terrain: str
  difficulty: float
  parameter: float  # The study's quantity: slope angle (deg), else metres.
  near_edge_x: float
  far_edge_x: float
  landing_height: float
  approach_height: float
  approach_start_x: float
  end_x: float
  half_width: float
  pit_floor_z: float
  # Lateral edges (y_right, y_left) of the bridge's walkway; None otherwise.
  bridge_y: Optional[Tuple[float, float]] = None

  @property
  def obstacle_region(self):
    """(x_min, x_max) of the obstacle along the walking direction."""
    return (self.near_edge_x, self.far_edge_x)


class TerrainArena(composer.Arena):
  """A composer Arena with a difficulty in [0, 1] and exact geometry."""

  terrain_name = "abstract"
  # The terrain is laid out ahead of the start along +x, so episodes start
  # facing +x; on ground that is the same in every direction (flat) the
  # start heading is random.
  laid_out_along_x = True

  def _build(self, name=None, difficulty=0.0, seed=0):
    """Builds the MJCF at `difficulty`; random terrains draw their compiled
    layout from `seed`, so `height_at` holds before any `regenerate`."""
    super()._build(name=name or self.terrain_name)
    self._difficulty = check_difficulty(difficulty)
    self._build_seed = seed
    self.mjcf_model.visual.headlight.set_attributes(
        ambient=[0.4, 0.4, 0.4], diffuse=[0.6, 0.6, 0.6], specular=[0.1, 0.1, 0.1])
    self.mjcf_model.asset.add("texture", name="sky", type="skybox", builtin="gradient",
                              rgb1=[0.55, 0.65, 0.78], rgb2=[0.12, 0.14, 0.18],
                              width=64, height=64)
    # A low sun from the side, so that edges and steps show in pictures.
    self.mjcf_model.worldbody.add("light", name="sun", directional=True, pos=[0, 0, 20],
                                  dir=[0.35, 0.6, -1.0], diffuse=[0.45, 0.45, 0.45],
                                  specular=[0.1, 0.1, 0.1], castshadow=False)
    self._build_terrain()

  def _build_terrain(self):
    raise NotImplementedError

  @property
  def difficulty(self):
    return self._difficulty

  def regenerate(self, physics, difficulty, random_state):
    """Sets this episode's terrain at `difficulty`, editing `physics` in place."""
    self._difficulty = check_difficulty(difficulty)
    self._regenerate(physics, random_state)

  def _regenerate(self, physics, random_state):
    """Subclasses move and resize their geoms here. Flat ground has nothing to do."""

  @property
  def ground_geoms(self):
    """Every terrain geom of this arena (MJCF elements), for contact tests."""
    return tuple(g for g in self.mjcf_model.find_all("geom", exclude_attachments=True)
                 if g.group == TERRAIN_GEOM_GROUP)

  @property
  def geometry(self):
    """The apparatus' `ApparatusGeometry`; None for the standard terrains."""
    return None

  def height_at(self, xy):
    """Height (m, world z) of the support surface under world points `xy` (..., 2)."""
    raise NotImplementedError
