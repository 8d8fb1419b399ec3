"""Running mean and variance of observations (Welford), saved with the params.

The statistics are kept in float64 on the host so that merging millions of
samples loses no precision; the policy receives a float32 (mean, std) view.
They are updated after each learning step, never during one, so the actor
that collected a batch and the learner that trains on it see the same
normalisation (the ratio at the first minibatch is exactly 1).
"""

import dataclasses
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np


class NormalizerParams(NamedTuple):
  """What the jitted policy needs: float32 mean and standard deviation."""
  mean: jnp.ndarray
  std: jnp.ndarray


@dataclasses.dataclass
class RunningStatistics:
  """Welford running statistics of a fixed-size vector.

  Attributes:
    count: number of samples merged so far.
    mean: running mean, float64.
    m2: running sum of squared deviations from the mean, float64.
  """
  count: float
  mean: np.ndarray
  m2: np.ndarray

  @classmethod
  def create(cls, size: int) -> 'RunningStatistics':
    return cls(count=0.0, mean=np.zeros(size), m2=np.zeros(size))

  @property
  def variance(self) -> np.ndarray:
    """Population variance; 1 before any sample (an identity normaliser)."""
    if self.count == 0:
      return np.ones_like(self.mean)
    return self.m2 / self.count

  def update(self, batch: np.ndarray) -> None:
    """Merges a [n, size] batch (Chan et al.'s parallel Welford update)."""
    batch = np.asarray(batch, np.float64).reshape(-1, self.mean.shape[0])
    n = batch.shape[0]
    if n == 0:
      return
    batch_mean = batch.mean(axis=0)
    batch_m2 = ((batch - batch_mean) ** 2).sum(axis=0)
    total = self.count + n
    delta = batch_mean - self.mean
    self.mean = self.mean + delta * (n / total)
    self.m2 = self.m2 + batch_m2 + delta ** 2 * (self.count * n / total)
    self.count = total

  def params(self, enabled: bool = True,
             std_floor: float = 1e-2) -> NormalizerParams:
    """The float32 view the policy uses; identity when disabled.

    Args:
      enabled: with False, returns mean 0 and std 1 (no normalisation).
      std_floor: lower bound on the std, so a (nearly) constant input is not
        blown up into a huge one.
    """
    size = self.mean.shape[0]
    if not enabled:
      return NormalizerParams(np.zeros(size, np.float32),
                              np.ones(size, np.float32))
    std = np.maximum(np.sqrt(self.variance), std_floor)
    return NormalizerParams(self.mean.astype(np.float32),
                            std.astype(np.float32))

  def save(self) -> dict:
    return {'count': np.asarray(self.count, np.float64), 'mean': self.mean,
            'm2': self.m2}

  def restore(self, state: dict) -> None:
    self.count = float(state['count'])
    self.mean = np.asarray(state['mean'], np.float64)
    self.m2 = np.asarray(state['m2'], np.float64)


def normalize(observation, params: NormalizerParams, clip: float):
  """Standardises and clips an observation (works on any leading axes)."""
  return jnp.clip((observation - params.mean) / params.std, -clip, clip)
