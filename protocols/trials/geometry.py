"""The apparatus as the protocols see it: edges, regions and surfaces.

The arena that built the terrain is the one place that knows its geometry
(cassie_suite.arenas). This module only copies what the arena reports into a
small frozen record (`from_arena`) and answers the questions the protocols
ask of it: which surface a point is over, and what the difficulty is in its
natural unit (measured from the geometry, not from a second copy of the
study's maps).

Conventions (shared with the arenas): the robot walks along +x; the near
edge is where the approach surface ends; the obstacle region is
[near_edge_x, far_edge_x) along x; the landing starts at far_edge_x. A
drop-off has no region (near == far); a gap's region is the pit; a slope's
region is the sloped surface (horizontal extent); a bridge's region is the
walkway's length, and inside it only |y - centre| <= width / 2 is walkway.
"""
import dataclasses
import math
from typing import Optional, Tuple

import numpy as np

APPARATUS = ("slope", "dropoff", "gap", "bridge")
SURFACES = ("approach", "obstacle", "landing", "pit")
# What the difficulty sets, per apparatus: (quantity, unit).
NATURAL_QUANTITY = {
    "slope": ("slope angle", "deg"),
    "dropoff": ("drop height", "m"),
    "gap": ("gap width", "m"),
    "bridge": ("bridge width", "m"),
}


@dataclasses.dataclass(frozen=True)
class Apparatus:
  """Geometry of one test apparatus at one difficulty (world frame, m).

  Attributes:
    kind: one of APPARATUS.
    near_edge_x: x where the approach ends and the obstacle begins.
    far_edge_x: x where the obstacle region ends and the landing begins
      (equal to near_edge_x for a drop-off).
    approach_height: z of the approach surface.
    landing_height: z of the landing surface.
    walkway_y: (y_min, y_max) of the bridge's walkway; None otherwise.
    half_width: the platforms end at |y| = half_width (beyond: pit); None
      if they do not end.
    parameter: the difficulty in its natural unit as the arena reports it
      (slope angle in deg, else m); None to measure it from the geometry.
  """
  kind: str
  near_edge_x: float
  far_edge_x: float
  approach_height: float = 0.0
  landing_height: float = 0.0
  walkway_y: Optional[Tuple[float, float]] = None
  half_width: Optional[float] = None
  parameter: Optional[float] = None

  def __post_init__(self):
    if self.kind not in APPARATUS:
      raise ValueError(f"apparatus must be one of {APPARATUS}, got {self.kind!r}")
    if self.far_edge_x < self.near_edge_x:
      raise ValueError("far_edge_x must not be before near_edge_x")
    if (self.kind == "bridge") != (self.walkway_y is not None):
      raise ValueError("walkway_y is required for a bridge and only for a bridge")

  @property
  def centre_y(self):
    """y of the apparatus's centre line (the bridge's walkway centre, else 0)."""
    return 0.0 if self.walkway_y is None else (self.walkway_y[0] + self.walkway_y[1]) / 2

  @property
  def natural_quantity(self):
    return NATURAL_QUANTITY[self.kind][0]

  @property
  def natural_unit(self):
    return NATURAL_QUANTITY[self.kind][1]

  @property
  def natural_value(self):
    """The difficulty in its natural unit: the arena's, else measured."""
    if self.parameter is not None:
      return self.parameter
    if self.kind == "slope":
      drop = self.approach_height - self.landing_height
      return math.degrees(math.atan2(drop, self.far_edge_x - self.near_edge_x))
    if self.kind == "dropoff":
      return self.approach_height - self.landing_height
    if self.kind == "gap":
      return self.far_edge_x - self.near_edge_x
    return self.walkway_y[1] - self.walkway_y[0]

  def surface_at(self, x, y):
    """Names the surface under world points (x, y): one of SURFACES.

    Vectorised: returns a numpy array of str with the broadcast shape of
    x and y (a plain str for scalars). A point exactly on the near edge is
    on the obstacle (or landing, for a drop-off); on the far edge, landing.
    """
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    in_region = (x >= self.near_edge_x) & (x < self.far_edge_x)
    surface = np.where(x < self.near_edge_x, "approach", "landing").astype("<U8")
    if self.kind == "slope":
      surface[in_region] = "obstacle"
    elif self.kind == "gap":
      surface[in_region] = "pit"
    elif self.kind == "bridge":
      on_walkway = (y >= self.walkway_y[0]) & (y <= self.walkway_y[1])
      surface[in_region & on_walkway] = "obstacle"
      surface[in_region & ~on_walkway] = "pit"
    if self.half_width is not None:
      surface[np.abs(y) > self.half_width] = "pit"
    return surface.item() if surface.ndim == 0 else surface

  def walkway_margin(self, y):
    """Signed distance (m) from y to the nearer lateral edge of the bridge's
    walkway, positive inside it; None for other apparatus."""
    if self.walkway_y is None:
      return None
    return float(min(y - self.walkway_y[0], self.walkway_y[1] - y))

  def as_dict(self):
    return dataclasses.asdict(self)


# Attribute names an arena may use for each field; the first found is read.
_ARENA_FIELDS = {
    "near_edge_x": ("near_edge_x", "near_edge"),
    "far_edge_x": ("far_edge_x", "far_edge"),
    "approach_height": ("approach_height",),
    "landing_height": ("landing_height",),
    "walkway_y": ("bridge_y", "walkway_y", "bridge_lateral_edges"),
    "half_width": ("half_width",),
    "parameter": ("parameter",),
}


def from_arena(arena):
  """Reads an apparatus arena's geometry into an Apparatus.

  Looks, in order, for `arena.apparatus_geometry()` returning a mapping
  with the Apparatus field names, then for fields named as in _ARENA_FIELDS
  (properties or zero-argument methods) on `arena.geometry` (an object or
  a mapping) and on the arena itself.

  Raises:
    ValueError: if the arena is not a test apparatus or lacks a field.
  """
  kind = getattr(arena, "terrain_name", None)
  if kind not in APPARATUS:
    raise ValueError(f"arena {kind!r} is not a test apparatus {APPARATUS}")
  if hasattr(arena, "apparatus_geometry"):
    fields = dict(arena.apparatus_geometry())
    fields.pop("kind", None)
    return _make(kind, fields)
  fields = {}
  sources = [arena]
  geometry = getattr(arena, "geometry", None)
  if geometry is not None:
    sources.insert(0, geometry)
  for field, names in _ARENA_FIELDS.items():
    for source in sources:
      value = _lookup(source, names)
      if value is not None:
        fields[field] = value
        break
  if kind != "bridge":
    fields.pop("walkway_y", None)
  return _make(kind, fields)


def _lookup(source, names):
  for name in names:
    if isinstance(source, dict):
      value = source.get(name)
    else:
      value = getattr(source, name, None)
    if callable(value):
      value = value()
    if value is not None:
      return value
  return None


def _make(kind, fields):
  missing = [f for f in ("near_edge_x", "far_edge_x") if fields.get(f) is None]
  if missing:
    raise ValueError(f"the {kind} arena does not report {missing}")
  if fields.get("walkway_y") is not None:
    fields["walkway_y"] = tuple(sorted(float(v) for v in fields["walkway_y"]))
  for f in ("near_edge_x", "far_edge_x", "approach_height", "landing_height", "half_width",
            "parameter"):
    if f in fields:
      fields[f] = float(fields[f])
  return Apparatus(kind=kind, **fields)
