"""Ridges, stairs and blocks: the difficulty ranges, layouts and pool limits."""
import numpy as np
import pytest
from dm_control import mjcf

from cassie_suite import arenas
from cassie_suite.arenas import measure
from cassie_suite.arenas import standard

SEEDS = range(40)


@pytest.fixture(scope="module")
def compiled():
  out = {}
  for name in ("ridges", "stairs", "blocks"):
    arena = arenas.make(name)
    out[name] = (arena, mjcf.Physics.from_mjcf_model(arena.mjcf_model))
  return out


def _steps(edges, tops):
  """Height changes between neighbouring intervals (ground on both ends)."""
  z = np.concatenate([[0.0], tops, [0.0]])
  return np.diff(z)


@pytest.mark.parametrize("d", [0.0, 0.5, 1.0])
def test_ridges_follow_their_range(compiled, d):
  arena, physics = compiled["ridges"]
  h = 0.05 + 0.20 * d
  for seed in SEEDS:
    arena.regenerate(physics, d, np.random.RandomState(seed))
    edges, tops = arena.profile
    bars = tops > 0
    depth = np.diff(edges)
    assert bars.sum() >= 4
    assert np.all((tops[bars] >= 0.5 * h - 1e-12) & (tops[bars] <= h + 1e-12))
    assert np.all((depth[bars] >= 0.2) & (depth[bars] <= 0.6))
    assert np.all(depth[~bars][1:-1] >= 1.0 - 1e-12)  # Flat between bars.
    assert edges[0] >= standard.FEATURE_START_X and edges[-1] <= standard.FEATURE_END_X


@pytest.mark.parametrize("d", [0.0, 0.5, 1.0])
def test_stairs_follow_their_range(compiled, d):
  arena, physics = compiled["stairs"]
  rise = 0.04 + 0.16 * d
  for seed in SEEDS:
    arena.regenerate(physics, d, np.random.RandomState(seed))
    edges, tops = arena.profile
    steps = np.abs(_steps(edges, tops))
    risers = steps[steps > 1e-9]
    assert np.all((risers >= 0.8 * rise - 1e-9) & (risers <= rise + 1e-9))
    treads = np.diff(edges)[tops > 0]
    assert np.all(treads >= 0.25 - 1e-9)
    assert tops[-1] == 0.0 and np.all(tops >= 0)  # Every flight comes back down.
    assert np.sum(tops > 0) <= arena._pool_size  # pylint: disable=protected-access


def test_stairs_flights_lengthen_with_difficulty(compiled):
  arena, physics = compiled["stairs"]
  highest = {}
  for d in (0.0, 1.0):
    peaks = []
    for seed in SEEDS:
      arena.regenerate(physics, d, np.random.RandomState(seed))
      peaks.append(arena.profile[1].max())
    highest[d] = max(peaks)
  assert highest[0.0] <= 3 * 0.04 + 1e-9
  assert highest[1.0] > 1.0


@pytest.mark.parametrize("d", [0.0, 0.5, 1.0])
def test_blocks_follow_their_range(compiled, d):
  arena, physics = compiled["blocks"]
  arena.regenerate(physics, d, np.random.RandomState(4))
  heights = arena.heights
  assert heights.shape == (standard.Blocks.COLS, standard.Blocks.ROWS)
  assert heights.min() >= 0 and heights.max() <= 0.05 + 0.20 * d
  assert heights.max() > 0.8 * (0.05 + 0.20 * d)
  # Each block is where the grid says: a ray at its centre sees its top.
  physics.forward()
  i, j = 7, 3
  xy = [standard.FEATURE_START_X + (i + 0.5) * 0.6, -3.0 + (j + 0.5) * 0.6]
  assert measure.surface_z(physics, [xy])[0] == pytest.approx(heights[i, j], abs=1e-9)


@pytest.mark.parametrize("name", ["ridges", "stairs", "blocks"])
def test_features_lie_ahead_of_the_start(compiled, name):
  arena, physics = compiled[name]
  arena.regenerate(physics, 1.0, np.random.RandomState(9))
  behind = np.random.RandomState(0).uniform([-10, -6], [1.99, 6], (500, 2))
  np.testing.assert_array_equal(arena.height_at(behind), 0.0)
  ahead = np.stack([np.linspace(2, 14, 2000), np.zeros(2000)], -1)
  assert arena.height_at(ahead).max() > 0.1
