"""The protocols' view of an apparatus: surfaces, natural values, from_arena."""
import types

import numpy as np
import pytest

from protocols.trials import geometry


def test_surfaces_of_each_apparatus():
  slope = geometry.Apparatus("slope", 0.0, 1.0, landing_height=-0.5)
  assert list(slope.surface_at([-0.1, 0.0, 0.5, 1.0], 0.0)) == [
      "approach", "obstacle", "obstacle", "landing"]
  drop = geometry.Apparatus("dropoff", 2.0, 2.0, landing_height=-0.3)
  assert list(drop.surface_at([1.99, 2.0, 3.0], 0.0)) == ["approach", "landing", "landing"]
  gap = geometry.Apparatus("gap", 0.0, 0.4)
  assert list(gap.surface_at([-0.1, 0.2, 0.4], 0.0)) == ["approach", "pit", "landing"]
  assert gap.surface_at(0.2, 5.0) == "pit"


def test_natural_values_are_measured_from_the_geometry():
  length = 1.5 * np.cos(np.radians(30))
  slope = geometry.Apparatus("slope", 0.0, length, landing_height=-1.5 * np.sin(np.radians(30)))
  assert slope.natural_value == pytest.approx(30.0)
  assert (slope.natural_quantity, slope.natural_unit) == ("slope angle", "deg")
  assert geometry.Apparatus("slope", 0.0, 0.0, landing_height=-1.5).natural_value == 90.0
  drop = geometry.Apparatus("dropoff", 0, 0, landing_height=-0.6)
  assert drop.natural_value == pytest.approx(0.6)
  assert geometry.Apparatus("gap", 0.0, 0.35).natural_value == pytest.approx(0.35)
  bridge = geometry.Apparatus("bridge", 0.0, 1.5, walkway_y=(-0.26, 0.26))
  assert bridge.natural_value == pytest.approx(0.52)


def test_from_arena_reads_attributes_or_a_geometry_method():
  arena = types.SimpleNamespace(terrain_name="bridge", near_edge_x=4.0, far_edge_x=lambda: 5.5,
                                landing_height=0.0, bridge_lateral_edges=(-0.05, 0.05))
  got = geometry.from_arena(arena)
  assert got == geometry.Apparatus("bridge", 4.0, 5.5, walkway_y=(-0.05, 0.05))
  arena = types.SimpleNamespace(terrain_name="dropoff", apparatus_geometry=lambda: dict(
      near_edge_x=4.0, far_edge_x=4.0, landing_height=-0.75))
  assert geometry.from_arena(arena).natural_value == pytest.approx(0.75)


def test_walkway_margin_is_signed_distance_to_the_nearer_bridge_edge():
  bridge = geometry.Apparatus("bridge", 0.0, 1.5, walkway_y=(-0.1, 0.3))
  assert bridge.walkway_margin(0.25) == pytest.approx(0.05)
  assert bridge.walkway_margin(-0.15) == pytest.approx(-0.05)
  assert geometry.Apparatus("gap", 0.0, 0.5).walkway_margin(0.0) is None


def test_beyond_the_platforms_half_width_is_pit():
  gap = geometry.Apparatus("gap", 0.0, 0.5, half_width=5.0)
  assert list(gap.surface_at([-1.0, -1.0, 2.0], [0.0, 5.1, -6.0])) == ["approach", "pit", "pit"]


def test_bad_geometry_raises():
  with pytest.raises(ValueError):
    geometry.from_arena(types.SimpleNamespace(terrain_name="hills"))
  with pytest.raises(ValueError):
    geometry.from_arena(types.SimpleNamespace(terrain_name="gap", near_edge_x=1.0))
  with pytest.raises(ValueError):
    geometry.Apparatus("bridge", 0.0, 1.5)  # no walkway
  with pytest.raises(ValueError):
    geometry.Apparatus("gap", 1.0, 0.5)


@pytest.mark.parametrize("kind", geometry.APPARATUS)
def test_the_world_arenas_read_back_and_agree_with_their_height_at(kind):
  arenas = pytest.importorskip("cassie_suite.arenas")
  if not hasattr(arenas, "make"):
    pytest.skip("cassie_suite.arenas has no apparatus yet")
  for d in (0.0, 0.3, 1.0):
    arena = arenas.make(kind, difficulty=d)
    layout = geometry.from_arena(arena)
    reported = arena.geometry
    assert (layout.near_edge_x, layout.far_edge_x) == (reported.near_edge_x, reported.far_edge_x)
    assert layout.natural_value == pytest.approx(reported.parameter)
    rng = np.random.default_rng(0)
    xy = np.stack([rng.uniform(layout.near_edge_x - 2, layout.far_edge_x + 2, 2000),
                   rng.uniform(-1.0, 1.0, 2000)], axis=1)
    surface = layout.surface_at(xy[:, 0], xy[:, 1])
    height = arena.height_at(xy)
    pit = height <= reported.pit_floor_z + 1e-9
    np.testing.assert_array_equal(surface == "pit", pit)
    np.testing.assert_allclose(height[surface == "approach"], reported.approach_height)
    np.testing.assert_allclose(height[surface == "landing"], reported.landing_height)
