"""A fixed pool of box geoms that an arena moves and resizes per episode.

Editing a compiled model's geoms is cheap, but MuJoCo caches bounds that it
will not recompute: each geom's bounding sphere (`geom_rbound`) and local box
(`geom_aabb`), and the bounding-volume hierarchy of every body
(`bvh_aabb`). The world body is paired with every robot body without a
broadphase test, and its geoms are then culled with that hierarchy, so a box
moved without refitting the hierarchy is silently passed through. The
compiler also marks geoms compiled unrotated as sharing the world's
orientation, after which kinematics ignores `geom_quat`. `BoxPool` keeps
the per-geom bounds and that mark right and `refit_world_bvh` refits the
world body's hierarchy; the tests drop bodies on moved boxes to check this.
"""
import mujoco
import numpy as np

from cassie_suite.arenas import base

# Unused boxes are parked just below the ground at their nominal place rather
# than far away: the hierarchy's shape was chosen from the compiled positions,
# so keeping every box near where it was compiled keeps the refitted
# hierarchy tight (and the collision cost low).
PARK_HALF_SIZE = (0.05, 0.05, 0.05)


def _quat_to_mat(quat):
  """Rotation matrices (n, 3, 3) from unit quaternions (n, 4), w first."""
  w, x, y, z = np.moveaxis(np.asarray(quat, dtype=float), -1, 0)
  return np.stack([
      np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
      np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
      np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
  ], -2)


def quat_about_y(angle):
  """Quaternion (w, x, y, z) of a rotation by `angle` (rad) about +y."""
  return np.array([np.cos(angle / 2), 0.0, np.sin(angle / 2), 0.0])


class BoxPool:
  """`count` box geoms in the world body, set as a batch.

  Boxes are described by centres (n, 3), half sizes (n, 3) and optionally
  quaternions (n, 4). Rows beyond those given are parked.
  """

  def __init__(self, mjcf_model, prefix, count, park_positions, rgba, material=None):
    """Adds the geoms to `mjcf_model`.

    Args:
      mjcf_model: the arena's MJCF root.
      prefix: geom name prefix.
      count: number of boxes.
      park_positions: (count, 3) centres used while a box is unused; also its
        compiled position unless `set_mjcf` is called.
      rgba: one colour (4,) or one per box (count, 4).
      material: optional material name.
    """
    self.count = count
    self._park = np.asarray(park_positions, dtype=float).reshape(count, 3)
    rgba = np.broadcast_to(np.asarray(rgba, dtype=float), (count, 4))
    self.geoms = []
    for i in range(count):
      kwargs = dict(name=f"{prefix}{i}", type="box", pos=self._park[i], size=PARK_HALF_SIZE,
                    rgba=rgba[i], group=base.TERRAIN_GEOM_GROUP)
      if material:
        kwargs["material"] = material
      self.geoms.append(mjcf_model.worldbody.add("geom", **kwargs))

  def _full(self, centers, half_sizes, quats):
    """Pads a batch of n <= count boxes with parked ones."""
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    n = len(centers)
    if n > self.count:
      raise ValueError(f"{n} boxes asked of a pool of {self.count}")
    pos = self._park.copy()
    size = np.tile(PARK_HALF_SIZE, (self.count, 1))
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (self.count, 1))
    pos[:n] = centers
    size[:n] = np.asarray(half_sizes, dtype=float).reshape(n, 3)
    if quats is not None:
      quat[:n] = np.asarray(quats, dtype=float).reshape(n, 4)
    if np.any(size <= 0):
      raise ValueError("box half sizes must be positive")
    return pos, size, quat

  def set_mjcf(self, centers, half_sizes, quats=None):
    """Writes a layout into the MJCF (before compiling)."""
    pos, size, quat = self._full(centers, half_sizes, quats)
    for geom, p, s, q in zip(self.geoms, pos, size, quat):
      geom.pos, geom.size, geom.quat = p, s, q

  def element_ids(self, physics):
    return np.asarray(physics.bind(self.geoms).element_id)

  def set(self, physics, centers, half_sizes, quats=None):
    """Writes a layout into the compiled model, keeping its bounds consistent.

    Call `refit_world_bvh(physics)` once after the last pool is set, and
    `physics.forward()` (composer's reset does) before casting rays.
    """
    pos, size, quat = self._full(centers, half_sizes, quats)
    ids = self.element_ids(physics)
    model = physics.model
    model.geom_pos[ids] = pos
    model.geom_size[ids] = size
    model.geom_quat[ids] = quat
    model.geom_aabb[ids, :3] = 0.0  # A box's local bounding box is itself.
    model.geom_aabb[ids, 3:] = size
    model.geom_rbound[ids] = np.linalg.norm(size, axis=1)
    # The compiler marks a geom compiled with the world's orientation as
    # sharing it, and kinematics then ignores geom_quat: clear the mark.
    model.geom_sameframe[ids] = mujoco.mjtSameFrame.mjSAMEFRAME_NONE


def refit_world_bvh(physics):
  """Refits the world body's bounding-volume hierarchy to its geoms' poses.

  The hierarchy's shape is kept; leaves get their geom's world-aligned box
  and every inner node the union of its children, deepest first (MuJoCo
  stores a parent before its children, in the body frame, which for the world
  body is the world frame).
  """
  model = physics.model
  adr, num = int(model.body_bvhadr[0]), int(model.body_bvhnum[0])
  if adr < 0 or num == 0:
    return
  nodes = np.arange(adr, adr + num)
  child = model.bvh_child[nodes]  # Relative to adr; -1 if none.
  leaf = (child[:, 0] < 0) & (child[:, 1] < 0)
  lo = np.empty((num, 3))
  hi = np.empty((num, 3))

  geoms = model.bvh_nodeid[nodes[leaf]]
  rot = _quat_to_mat(model.geom_quat[geoms])
  center = model.geom_pos[geoms] + np.einsum("nij,nj->ni", rot, model.geom_aabb[geoms, :3])
  half = np.einsum("nij,nj->ni", np.abs(rot), model.geom_aabb[geoms, 3:])
  lo[leaf], hi[leaf] = center - half, center + half

  depth = model.bvh_depth[nodes]
  for level in range(int(depth.max()), -1, -1):
    inner = np.flatnonzero(~leaf & (depth == level))
    if not len(inner):
      continue
    c = child[inner]
    c0 = np.where(c[:, 0] >= 0, c[:, 0], c[:, 1])
    c1 = np.where(c[:, 1] >= 0, c[:, 1], c[:, 0])
    lo[inner] = np.minimum(lo[c0], lo[c1])
    hi[inner] = np.maximum(hi[c0], hi[c1])
  # Stored as centre and half size, a node that holds a plane (half size
  # 1e10) loses digits; pad every node by more than that rounding so the
  # hierarchy stays conservative.
  pad = 1e-9 + 8 * np.finfo(float).eps * np.maximum(np.abs(lo), np.abs(hi))
  lo, hi = lo - pad, hi + pad
  model.bvh_aabb[nodes, :3] = (lo + hi) / 2
  model.bvh_aabb[nodes, 3:] = (hi - lo) / 2


def add_ground(mjcf_model, name, z, rgb1, rgb2, size=60.0):
  """Adds a checkered plane at height `z` (its own texture and material)."""
  mjcf_model.asset.add(
      "texture", name=f"{name}_tex", type="2d", builtin="checker", width=256, height=256,
      rgb1=rgb1, rgb2=rgb2, mark="edge", markrgb=[0.55, 0.55, 0.55])
  mjcf_model.asset.add("material", name=f"{name}_mat", texture=f"{name}_tex",
                       texrepeat=[1, 1], texuniform=True, reflectance=0.05)
  return mjcf_model.worldbody.add(
      "geom", name=name, type="plane", pos=[0, 0, z], size=[size, size, 0.25],
      material=f"{name}_mat", group=base.TERRAIN_GEOM_GROUP)
