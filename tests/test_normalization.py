"""Running observation statistics."""

import numpy as np

from agents.ppo import normalization


def test_merged_batches_equal_statistics_of_everything():
  rng = np.random.RandomState(0)
  data = rng.normal(3.0, [0.1, 10.0, 1.0], size=(1000, 3))
  stats = normalization.RunningStatistics.create(3)
  for part in np.array_split(data, [10, 11, 500]):
    stats.update(part)
  np.testing.assert_allclose(stats.mean, data.mean(axis=0), rtol=1e-6)
  np.testing.assert_allclose(stats.variance, data.var(axis=0), rtol=1e-4)


def test_params_floor_std_and_disable():
  stats = normalization.RunningStatistics.create(2)
  stats.update(np.array([[1.0, 5.0], [1.0, 7.0]]))
  params = stats.params()
  assert params.mean.dtype == np.float32
  # A constant input gets the floor.
  np.testing.assert_allclose(params.std, [1e-2, 1.0], rtol=1e-3)
  identity = stats.params(enabled=False)
  np.testing.assert_array_equal(identity.mean, 0.0)
  np.testing.assert_array_equal(identity.std, 1.0)


def test_normalize_clips():
  params = normalization.NormalizerParams(np.zeros(2, np.float32),
                                          np.ones(2, np.float32))
  out = normalization.normalize(np.array([100.0, -0.5]), params, clip=5.0)
  np.testing.assert_allclose(out, [5.0, -0.5])


def test_save_restore_is_exact():
  stats = normalization.RunningStatistics.create(4)
  stats.update(np.random.RandomState(1).normal(size=(17, 4)))
  copy = normalization.RunningStatistics.create(4)
  copy.restore(stats.save())
  assert copy.count == stats.count
  np.testing.assert_array_equal(copy.mean, stats.mean)
  np.testing.assert_array_equal(copy.m2, stats.m2)
