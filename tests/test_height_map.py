"""The height-map observable: layout, orientation, and agreement with ray casts."""
import numpy as np
import pytest
from dm_control import mjcf

from cassie_suite import arenas
from cassie_suite.arenas import height_map
from cassie_suite.arenas import measure


@pytest.fixture(scope="module")
def compiled():
  out = {}
  for name in arenas.TERRAINS:
    arena = arenas.make(name)
    out[name] = (arena, mjcf.Physics.from_mjcf_model(arena.mjcf_model))
  return out


def test_grid_is_20_by_30_over_1_by_1p5_m_ahead():
  sampler = height_map.HeightMap(arenas.make("flat"))
  assert sampler.shape == (20, 30) == height_map.SHAPE
  local = sampler.local_points.reshape(20, 30, 2)
  np.testing.assert_allclose(local[0, :, 0], 0.025 + 0.05 * np.arange(30))  # Along, near to far.
  np.testing.assert_allclose(local[:, 0, 1], -0.475 + 0.05 * np.arange(20))  # Right to left.
  assert local[..., 0].min() > 0 and local[..., 0].max() < 1.5


def test_reference_is_subtracted_and_yaw_turns_the_grid(compiled):
  arena, physics = compiled["dropoff"]
  arena.regenerate(physics, 1.0, None)
  ahead = height_map.height_map(arena, (2.5, 0.0), 0.0, 1.0)
  assert ahead.shape == (20, 30)
  np.testing.assert_array_equal(ahead[:, :19], -1.0)  # x < 3.5: approach, 1 m below.
  np.testing.assert_array_equal(ahead[:, 21:], -2.5)  # Past the edge: 1.5 m lower.
  behind = height_map.height_map(arena, (2.5, 0.0), np.pi, 1.0)
  np.testing.assert_array_equal(behind, -1.0)


def test_across_axis_runs_from_right_to_left(compiled):
  arena, physics = compiled["bridge"]
  arena.regenerate(physics, 0.75, None)  # Walkway |y| <= 0.135.
  hm = height_map.height_map(arena, (3.6, 0.3), 0.0, 0.0)  # Walkway on the robot's right.
  assert np.all(hm[1:7, 5] == 0.0) and hm[0, 5] == -2.0 and np.all(hm[7:, 5] == -2.0)
  hm = height_map.height_map(arena, (3.6, 0.0), np.pi / 2, 0.0)  # Facing +y over the pit.
  assert hm[10, 0] == 0.0 and hm[10, 5] == -2.0  # On the walkway, then off its side.


@pytest.mark.parametrize("name", list(arenas.TERRAINS))
def test_every_cell_agrees_with_a_ray_cast(compiled, name):
  arena, physics = compiled[name]
  sampler = height_map.HeightMap(arena)
  rng = np.random.RandomState(1)
  for d in (0.0, 0.4, 1.0):
    arena.regenerate(physics, d, np.random.RandomState(int(10 * d)))
    physics.forward()
    for _ in range(3):
      xy = rng.uniform([-1.0, -1.0], [7.0, 1.0])
      yaw = rng.uniform(-0.6, 0.6)
      points = sampler.world_points(xy, yaw)
      rays = measure.surface_z(physics, points).reshape(20, 30)
      np.testing.assert_allclose(sampler(xy, yaw, 1.2), rays - 1.2, atol=1e-6,
                                 err_msg=f"{name} d={d}")


def test_sampler_is_cached_on_the_arena(compiled):
  arena, _ = compiled["gap"]
  height_map.height_map(arena, (0, 0), 0.0, 1.0)
  sampler = arena._height_map_sampler  # pylint: disable=protected-access
  height_map.height_map(arena, (1, 0), 0.5, 1.0)
  assert arena._height_map_sampler is sampler  # pylint: disable=protected-access
