"""The terrain registry: names, errors, and what every arena promises."""
import numpy as np
import pytest
from dm_control import mjcf

from cassie_suite import arenas

NAMES = ("flat", "hills", "ridges", "blocks", "stairs", "slope", "dropoff", "gap", "bridge")


@pytest.fixture(scope="module")
def compiled():
  """Every arena, compiled once for the module."""
  out = {}
  for name in NAMES:
    arena = arenas.make(name)
    out[name] = (arena, mjcf.Physics.from_mjcf_model(arena.mjcf_model))
  return out


def test_registry_holds_the_nine_terrains():
  assert tuple(arenas.TERRAINS) == NAMES
  assert set(arenas.STANDARD_TERRAINS) | set(arenas.APPARATUS) == set(NAMES)
  for name, cls in arenas.TERRAINS.items():
    assert cls.terrain_name == name
    assert issubclass(cls, arenas.TerrainArena)


def test_unknown_terrain_names_the_allowed_ones():
  with pytest.raises(ValueError, match="allowed terrains: flat, hills, ridges"):
    arenas.arena_class("lava")
  with pytest.raises(ValueError, match="bridge"):
    arenas.make("ramp")


@pytest.mark.parametrize("bad", [-0.01, 1.01, float("nan"), float("inf")])
def test_difficulty_out_of_range_is_refused(compiled, bad):
  with pytest.raises(ValueError, match=r"\[0, 1\]"):
    arenas.make("gap", difficulty=bad)
  arena, physics = compiled["stairs"]
  with pytest.raises(ValueError, match=r"\[0, 1\]"):
    arena.regenerate(physics, bad, np.random.RandomState(0))


def test_regenerate_edits_the_compiled_model_in_place(compiled):
  for name, (arena, physics) in compiled.items():
    model = physics.model.ptr
    arena.regenerate(physics, 0.8, np.random.RandomState(3))
    assert physics.model.ptr is model, name
    assert arena.difficulty == 0.8


def test_same_seed_same_terrain_other_seed_other_terrain(compiled):
  points = np.random.RandomState(0).uniform([-3, -4], [14, 4], (4000, 2))
  for name, (arena, physics) in compiled.items():
    arena.regenerate(physics, 0.6, np.random.RandomState(11))
    first, model_first = arena.height_at(points), physics.model.geom_pos.copy()
    arena.regenerate(physics, 0.6, np.random.RandomState(12))
    other = arena.height_at(points)
    arena.regenerate(physics, 0.6, np.random.RandomState(11))
    np.testing.assert_array_equal(arena.height_at(points), first, err_msg=name)
    np.testing.assert_array_equal(physics.model.geom_pos, model_first, err_msg=name)
    if name in ("hills", "ridges", "blocks", "stairs"):
      assert not np.array_equal(other, first), name


def test_start_is_flat_ground_at_zero_on_every_arena(compiled):
  # Within 1.8 m of the start (x = 0, y = 0) the ground is z = 0 whatever the
  # terrain, difficulty or seed, so Cassie's start pose is the same everywhere.
  r, a = np.meshgrid(np.linspace(0, 1.8, 19), np.linspace(-np.pi, np.pi, 73))
  disc = np.stack([r * np.cos(a), r * np.sin(a)], -1).reshape(-1, 2)
  for name, (arena, physics) in compiled.items():
    for d, seed in [(0.0, 1), (0.5, 2), (1.0, 3)]:
      arena.regenerate(physics, d, np.random.RandomState(seed))
      np.testing.assert_array_equal(arena.height_at(disc), 0.0, err_msg=f"{name} d={d}")


def test_height_at_is_vectorised(compiled):
  for name, (arena, _) in compiled.items():
    assert arena.height_at(np.zeros((3, 4, 2))).shape == (3, 4), name
    assert np.ndim(arena.height_at(np.zeros(2))) == 0, name


def test_ground_geoms_are_the_terrain(compiled):
  for name, (arena, physics) in compiled.items():
    ids = physics.bind(arena.ground_geoms).element_id
    assert len(ids) == physics.model.ngeom, name  # Nothing but terrain here.
