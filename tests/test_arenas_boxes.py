"""Moved and resized terrain geoms still collide where height_at says they are."""
import numpy as np
import pytest
from dm_control import mjcf

from cassie_suite import arenas
from cassie_suite.arenas import boxes

RADIUS = 0.03
TERRAINS = ("hills", "ridges", "blocks", "stairs", "slope", "dropoff", "gap", "bridge")


def _with_probes(arena):
  """Adds two free probes: one sphere, and a body of two spheres (other code path)."""
  for name, offsets in (("probe1", [(0, 0, 0)]), ("probe2", [(0, 0, 0), (0, 0, 0.2)])):
    body = arena.mjcf_model.worldbody.add("body", name=name, pos=[0, 0, 5 + len(offsets)])
    body.add("freejoint")
    for k, offset in enumerate(offsets):
      body.add("geom", name=f"{name}_{k}", type="sphere", size=[RADIUS], pos=offset, group=1)
  return arena


@pytest.fixture(scope="module")
def compiled():
  out = {}
  for name in TERRAINS:
    arena = _with_probes(arenas.make(name))
    out[name] = (arena, mjcf.Physics.from_mjcf_model(arena.mjcf_model))
  return out


def _terrain_contacts(physics, probe, z, xy, terrain_ids):
  """Number of contacts between probe `probe` placed at (xy, z) and terrain."""
  physics.data.qpos[:] = 0
  physics.data.qpos[3] = physics.data.qpos[10] = 1.0  # Unit quaternions.
  physics.data.qpos[:3] = [0, 0, 9]
  physics.data.qpos[7:10] = [0, 0, 11]
  start = 0 if probe == 1 else 7
  physics.data.qpos[start:start + 3] = [xy[0], xy[1], z]
  physics.forward()
  geoms = physics.data.contact.geom[:physics.data.ncon]
  return int(np.sum(np.isin(geoms, terrain_ids).any(axis=1)))


def _sample(name, rng, n):
  if name == "hills":
    return rng.uniform([-5, -10], [15, 10], (n, 2))
  if name in ("ridges", "stairs", "blocks"):
    return rng.uniform([1.5, -3.2], [14.5, 3.2], (n, 2))
  return rng.uniform([2.5, -1.0], [6.0, 1.0], (n, 2))


@pytest.mark.parametrize("name", TERRAINS)
def test_probe_touches_the_surface_after_regenerate(compiled, name):
  arena, physics = compiled[name]
  terrain_ids = physics.bind(arena.ground_geoms).element_id
  rng = np.random.RandomState(5)
  for d in (0.3, 1.0):
    arena.regenerate(physics, d, np.random.RandomState(int(100 * d)))
    for xy in _sample(name, rng, 25):
      h = float(arena.height_at(xy))
      # Highest surface within reach of the probe, to place it clear of walls.
      ring = xy + RADIUS * 1.5 * np.stack([np.cos(np.arange(8)), np.sin(np.arange(8))], -1)
      clear = max(h, float(np.max(arena.height_at(ring))))
      for probe in (1, 2):
        assert _terrain_contacts(physics, probe, h + 0.5 * RADIUS, xy, terrain_ids) > 0, (
            name, d, xy, probe)
        assert _terrain_contacts(physics, probe, clear + RADIUS + 0.01, xy, terrain_ids) == 0, (
            name, d, xy, probe)


def test_without_refit_a_moved_box_is_missed(compiled, monkeypatch):
  # Why refit_world_bvh exists: the compiled hierarchy culls the moved landing.
  arena, physics = compiled["dropoff"]
  terrain_ids = physics.bind(arena.ground_geoms).element_id
  arena.regenerate(physics, 1.0, None)  # Landing top at -1.5.
  monkeypatch.setattr(boxes, "refit_world_bvh", lambda physics: None)
  arena.regenerate(physics, 0.0, None)  # Landing top at 0, hierarchy still at -1.5.
  assert _terrain_contacts(physics, 2, 0.5 * RADIUS, (8.0, 0.0), terrain_ids) == 0
  monkeypatch.undo()
  arena.regenerate(physics, 0.0, None)
  assert _terrain_contacts(physics, 2, 0.5 * RADIUS, (8.0, 0.0), terrain_ids) > 0


def test_a_dropped_probe_rests_on_a_resized_block(compiled):
  arena, physics = compiled["blocks"]
  arena.regenerate(physics, 1.0, np.random.RandomState(7))
  xy = np.array([5.0 + 0.3, 0.3])  # The centre of a block.
  h = float(arena.height_at(xy))
  physics.data.qpos[:] = 0
  physics.data.qpos[3] = physics.data.qpos[10] = 1.0
  physics.data.qpos[:3] = [xy[0], xy[1], h + 0.3]
  physics.data.qpos[7:10] = [12.0, 2.0, 1.0]
  physics.data.qvel[:] = 0
  for _ in range(1500):
    physics.step()
  assert physics.data.qpos[2] == pytest.approx(h + RADIUS, abs=2e-3)


@pytest.mark.parametrize("name", TERRAINS)
def test_refitted_hierarchy_contains_every_geom(compiled, name):
  arena, physics = compiled[name]
  arena.regenerate(physics, 0.9, np.random.RandomState(1))
  physics.forward()
  m, d = physics.model, physics.data
  adr, num = m.body_bvhadr[0], m.body_bvhnum[0]
  aabb = m.bvh_aabb[adr:adr + num]
  lo, hi = aabb[:, :3] - aabb[:, 3:], aabb[:, :3] + aabb[:, 3:]
  tol = 1e-9
  for node in range(num):
    kids = [k for k in m.bvh_child[adr + node] if k >= 0]
    for k in kids:
      assert np.all(lo[node] <= lo[k] + tol) and np.all(hi[k] <= hi[node] + tol)
    if not kids:
      g = m.bvh_nodeid[adr + node]
      if m.geom_type[g] != 6:  # Boxes: check against their world corners.
        continue
      corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
      world = d.geom_xpos[g] + (corners * m.geom_size[g]) @ d.geom_xmat[g].reshape(3, 3).T
      assert np.all(world >= lo[node] - 1e-7) and np.all(world <= hi[node] + 1e-7), (name, g)


def test_unused_boxes_stay_under_the_ground(compiled):
  for name in ("ridges", "stairs"):
    arena, physics = compiled[name]
    arena.regenerate(physics, 0.0, np.random.RandomState(2))
    ids = physics.bind(arena._pool.geoms).element_id  # pylint: disable=protected-access
    tops = physics.model.geom_pos[ids, 2] + physics.model.geom_size[ids, 2]
    edges, profile_tops = arena.profile
    assert np.sum(tops > 0) == np.sum(profile_tops > 0)
    assert np.all(tops[tops <= 0] < 0), name
