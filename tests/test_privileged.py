"""The world's privileged observation (an asymmetric critic's), with known answers."""

import numpy as np
import pytest

import cassie_suite
from cassie_suite.arenas import base
from cassie_suite.tasks import privileged


def _geometry(terrain, bridge_y=None):
  return base.ApparatusGeometry(
      terrain=terrain, difficulty=0.4, parameter=0.3, near_edge_x=3.5, far_edge_x=4.0,
      landing_height=-0.2, approach_height=0.0, approach_start_x=-4.0, end_x=15.0,
      half_width=2.5, pit_floor_z=-2.0, bridge_y=bridge_y)


def _height_at(xy):
  # A step down of 0.2 m at x = 4: the landing of `_geometry`.
  return np.where(np.asarray(xy)[..., 0] >= 4.0, -0.2, 0.0)


def test_the_vector_says_where_the_obstacle_is_and_how_high_the_robot_stands():
  feet = np.array([[3.0, 0.1, 0.05], [4.2, -0.1, -0.1]])
  out = privileged.observation(_geometry('gap'), 0.4, [3.25, 0.3, 1.0], feet, _height_at)
  np.testing.assert_allclose(out, [0.25, 0.75, 0.3, 2.5, 0, 0, 1, 0, 0.4, 1.0, 0.05, 0.1])
  bridge = privileged.observation(_geometry('bridge', bridge_y=(0.2, 0.6)), 0.4,
                                  [-3.0, 0.3, 1.0], feet, _height_at)
  # 6.5 m before the near edge is clipped to 5; the walkway's centre is y = 0.4.
  np.testing.assert_allclose(bridge[:8], [5.0, 5.0, -0.1, 0.2, 0, 0, 0, 1])


def test_off_an_apparatus_only_the_heights_and_the_difficulty_are_given():
  feet = np.zeros((2, 3))
  out = privileged.observation(None, 0.7, [1.0, 2.0, 0.9], feet, lambda xy: np.zeros(len(xy)))
  np.testing.assert_allclose(out, [0] * 8 + [0.7, 0.9, 0, 0])


def test_the_mirror_swaps_the_feet_and_flips_the_sideways_offset():
  perm, sign = privileged.mirror()
  feet = np.array([[3.0, 0.1, 0.05], [3.0, -0.1, 0.12]])
  out = privileged.observation(_geometry('slope'), 0.4, [3.0, 0.3, 1.0], feet, _height_at)
  mirrored_feet = feet[::-1] * [1, -1, 1]
  expected = privileged.observation(_geometry('slope'), 0.4, [3.0, -0.3, 1.0], mirrored_feet,
                                    _height_at)
  np.testing.assert_allclose(out[perm] * sign, expected)


def test_the_task_option_adds_the_observation_last_and_mirrors_it():
  plain = cassie_suite.load('visual_single_gaps', difficulty=0.5)
  assert 'privileged' not in plain.reset().observation
  env = cassie_suite.load('visual_single_gaps', difficulty=0.5, privileged_observations=True,
                          approach={'distance': [1.0, 1.0], 'lateral': [0.2, 0.2]})
  observation = env.reset().observation
  assert list(observation)[-1] == 'privileged'
  values = observation['privileged']
  assert values.shape == (privileged.SIZE,)
  np.testing.assert_allclose(values[[0, 2, 3, 6, 8]], [1.0, 0.2, 2.5, 1.0, 0.5], atol=1e-6)
  maps = env.task.mirror_maps()
  assert len(maps.obs_perm) == sum(v.size for v in observation.values())
  with pytest.raises(ValueError, match='privileged_observations must be true or false'):
    cassie_suite.load('visual_single_gaps', privileged_observations='yes')
