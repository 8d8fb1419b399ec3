"""Observation flattening and mirror-map plumbing."""

import collections

from dm_env import specs
import numpy as np
import pytest

from agents.ppo import mirror
from agents.controllers import observations
import toy_envs


def test_flatten_keeps_dict_order_and_float32():
  obs = collections.OrderedDict(b=np.array([1.0, 2.0]),
                                a=np.array([3], np.int64), c=np.zeros((0,)))
  flat = observations.flatten_observation(obs)
  assert flat.dtype == np.float32
  np.testing.assert_array_equal(flat, [1.0, 2.0, 3.0])


def test_layout_and_size_follow_the_spec():
  spec = collections.OrderedDict(z=specs.Array((3,), float),
                                 y=specs.Array((2,), float))
  layout = observations.observation_layout(spec)
  assert list(layout.items()) == [('z', 3), ('y', 2)]
  assert observations.observation_size(spec) == 5


def test_mirror_maps_found_on_env_and_validated():
  maps = mirror.mirror_maps_of(toy_envs.PointMass())
  assert maps.obs_perm.dtype == np.int32
  maps.validate(4, 2)
  with pytest.raises(ValueError, match='expected'):
    maps.validate(5, 2)
  assert mirror.mirror_maps_of(toy_envs.CueRecall()) is None
