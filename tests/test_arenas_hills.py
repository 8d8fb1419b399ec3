"""Hills: the height field's amplitude, flat start and what the collider sees."""
import numpy as np
import pytest
from dm_control import mjcf

from cassie_suite import arenas
from cassie_suite.arenas import hills
from cassie_suite.arenas import measure


@pytest.fixture(scope="module")
def compiled():
  arena = arenas.make("hills", difficulty=0.3, seed=4)
  return arena, mjcf.Physics.from_mjcf_model(arena.mjcf_model)


def test_compiled_field_matches_height_at_before_any_regenerate(compiled):
  arena, physics = compiled
  physics.forward()
  xy = np.random.RandomState(0).uniform([-6, -11], [16, 11], (300, 2))
  np.testing.assert_allclose(measure.surface_z(physics, xy), arena.height_at(xy), atol=1e-6)


@pytest.mark.parametrize("d", [0.0, 0.5, 1.0])
def test_amplitude_follows_difficulty(compiled, d):
  arena, physics = compiled
  arena.regenerate(physics, d, np.random.RandomState(2))
  heights = arena.heights
  assert heights.min() == 0.0
  assert heights.max() <= hills.amplitude(d) + 1e-6
  assert heights.max() >= 0.6 * hills.amplitude(d)
  assert hills.amplitude(d) == pytest.approx(0.05 + 0.55 * d)


def test_field_fades_into_the_plane_at_its_border(compiled):
  arena, physics = compiled
  arena.regenerate(physics, 1.0, np.random.RandomState(3))
  h = arena.heights
  assert np.all(h[0] == 0) and np.all(h[-1] == 0) and np.all(h[:, 0] == 0)
  assert np.all(h[:, -1] == 0)
  far = [[hills.CENTER_X + hills.HALF_SIZE + 1, 0], [0, hills.HALF_SIZE + 1]]
  np.testing.assert_array_equal(arena.height_at(far), hills.PLANE_Z)
  physics.forward()
  np.testing.assert_allclose(measure.surface_z(physics, far), hills.PLANE_Z)


def test_regenerate_does_not_open_a_rendering_context(compiled):
  arena, physics = compiled
  arena.regenerate(physics, 0.5, np.random.RandomState(1))
  assert not physics._contexts  # pylint: disable=protected-access
