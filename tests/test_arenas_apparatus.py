"""The test apparatus: the study's maps, measured with rays in the compiled model."""
import numpy as np
import pytest
from dm_control import mjcf

from cassie_suite import arenas
from cassie_suite.arenas import apparatus
from cassie_suite.arenas import measure

LEVELS = (0.0, 0.25, 0.5, 0.75, 1.0)
CM = 0.01
HALF_DEG = 0.5


@pytest.fixture(scope="module")
def compiled():
  out = {}
  for name in arenas.APPARATUS:
    arena = arenas.make(name)
    out[name] = (arena, mjcf.Physics.from_mjcf_model(arena.mjcf_model))
  return out


def _at(compiled, name, d):
  arena, physics = compiled[name]
  arena.regenerate(physics, d, None)
  physics.forward()
  return arena, physics


def test_the_maps_are_the_studys():
  assert [apparatus.slope_angle_deg(d) for d in LEVELS] == [0, 22.5, 45, 67.5, 90]
  assert [apparatus.dropoff_height(d) for d in LEVELS] == [0, 0.375, 0.75, 1.125, 1.5]
  assert [apparatus.gap_width(d) for d in LEVELS] == [0, 0.25, 0.5, 0.75, 1.0]
  np.testing.assert_allclose([apparatus.bridge_width(d) for d in LEVELS],
                             [1.02, 0.77, 0.52, 0.27, 0.02])
  with pytest.raises(ValueError):
    apparatus.gap_width(1.5)


@pytest.mark.parametrize("d", LEVELS)
def test_slope_measured(compiled, d):
  arena, physics = _at(compiled, "slope", d)
  m = measure.measure_slope(physics, physics.bind(arena.board).element_id)
  assert m["angle_deg"] == pytest.approx(90 * d, abs=HALF_DEG)
  assert m["length"] == pytest.approx(1.5, abs=CM)
  assert m["top_x"] == pytest.approx(arena.geometry.near_edge_x, abs=CM)
  assert m["foot_x"] == pytest.approx(arena.geometry.far_edge_x, abs=CM)
  assert -m["drop"] == pytest.approx(arena.geometry.landing_height, abs=CM)


@pytest.mark.parametrize("d", LEVELS)
def test_dropoff_measured(compiled, d):
  arena, physics = _at(compiled, "dropoff", d)
  m = measure.measure_dropoff(physics)
  assert m["drop"] == pytest.approx(1.5 * d, abs=CM)
  if d > 0:
    assert m["edge_x"] == pytest.approx(arena.geometry.near_edge_x, abs=CM)


@pytest.mark.parametrize("d", LEVELS)
def test_gap_measured(compiled, d):
  arena, physics = _at(compiled, "gap", d)
  m = measure.measure_gap(physics)
  assert m["width"] == pytest.approx(1.0 * d, abs=CM)
  assert m["far_z"] == pytest.approx(0.0, abs=1e-9)  # Far side at approach height.
  if d > 0:
    assert m["depth"] >= 1.5
    assert (m["near_x"], m["far_x"]) == pytest.approx(arena.geometry.obstacle_region, abs=CM)


@pytest.mark.parametrize("d", LEVELS)
def test_bridge_measured(compiled, d):
  arena, physics = _at(compiled, "bridge", d)
  m = measure.measure_bridge(physics)
  assert m["width"] == pytest.approx(1.02 - 1.0 * d, abs=CM)
  assert m["width_spread"] < 1e-6
  assert m["length"] == pytest.approx(1.5, abs=CM)  # The pit it spans, beside it.
  assert m["spans"]
  assert m["depth"] >= 1.5
  assert m["pit_sides_deep"]  # At least 1.5 m of pit on each side of the walkway.
  assert (m["y_right"], m["y_left"]) == pytest.approx(arena.geometry.bridge_y, abs=CM)
  assert (m["near_x"], m["far_x"]) == pytest.approx(arena.geometry.obstacle_region, abs=CM)


@pytest.mark.parametrize("name", arenas.APPARATUS)
def test_layout_approach_landing_and_pit(compiled, name):
  for d in LEVELS:
    arena, physics = _at(compiled, name, d)
    g = arena.geometry
    assert (g.terrain, g.difficulty) == (name, d)
    assert g.near_edge_x - g.approach_start_x >= 4.0  # Approach >= 4 m.
    assert g.end_x - g.far_edge_x >= 3.0  # Landing >= 3 m.
    assert g.near_edge_x <= g.far_edge_x
    approach = np.stack([np.linspace(g.approach_start_x + 0.01, g.near_edge_x - 0.01, 50),
                         np.zeros(50)], -1)
    landing = np.stack([np.linspace(g.far_edge_x + 0.01, g.end_x - 0.01, 50), np.zeros(50)], -1)
    for points, z in ((approach, g.approach_height), (landing, g.landing_height)):
      np.testing.assert_allclose(arena.height_at(points), z, atol=1e-12)
      np.testing.assert_allclose(measure.surface_z(physics, points), z, atol=1e-9)
    outside = [[g.approach_start_x - 0.5, 0], [5.0, g.half_width + 0.5], [g.end_x + 0.5, 0]]
    np.testing.assert_allclose(arena.height_at(outside), g.pit_floor_z)
    np.testing.assert_allclose(measure.surface_z(physics, outside), g.pit_floor_z)
    assert g.approach_height - g.pit_floor_z >= 1.5


def test_gap_and_bridge_pits_report_the_pit_floor(compiled):
  arena, _ = _at(compiled, "gap", 0.5)
  assert arena.height_at([3.75, 0.0]) == apparatus.PIT_FLOOR_Z
  arena, _ = _at(compiled, "bridge", 0.5)
  assert arena.height_at([4.0, 0.0]) == 0.0
  assert arena.height_at([4.0, 0.3]) == apparatus.PIT_FLOOR_Z
  assert arena.geometry.bridge_y == pytest.approx((-0.26, 0.26))
