"""Left/right mirror maps of the walker, as the policy's mirror loss needs them.

The world provides `env.task.mirror_maps()` with `obs_perm, obs_sign,
act_perm, act_sign`: the mirrored flat observation is `obs[obs_perm] *
obs_sign` and the mirrored action `a[act_perm] * act_sign`.
"""

import dataclasses
from typing import Optional

import numpy as np


@dataclasses.dataclass(frozen=True)
class MirrorMaps:
  """Index permutations and signs that mirror observations and actions."""
  obs_perm: np.ndarray
  obs_sign: np.ndarray
  act_perm: np.ndarray
  act_sign: np.ndarray

  def validate(self, observation_size: int, action_size: int) -> None:
    for name, perm, sign, size in (
        ('obs', self.obs_perm, self.obs_sign, observation_size),
        ('act', self.act_perm, self.act_sign, action_size)):
      if perm.shape != (size,) or sign.shape != (size,):
        raise ValueError(
            f'mirror map {name}_perm/{name}_sign have shapes {perm.shape}/'
            f'{sign.shape}, expected ({size},)')
      if sorted(perm.tolist()) != list(range(size)):
        raise ValueError(f'mirror map {name}_perm is not a permutation')


def as_mirror_maps(maps) -> MirrorMaps:
  """Converts any object with the four attributes into `MirrorMaps`."""
  return MirrorMaps(
      obs_perm=np.asarray(maps.obs_perm, np.int32),
      obs_sign=np.asarray(maps.obs_sign, np.float32),
      act_perm=np.asarray(maps.act_perm, np.int32),
      act_sign=np.asarray(maps.act_sign, np.float32))


def mirror_maps_of(env) -> Optional[MirrorMaps]:
  """The environment's mirror maps, or None where it does not define them."""
  for owner in (getattr(env, 'task', None), env):
    getter = getattr(owner, 'mirror_maps', None)
    if callable(getter):
      maps = getter()
      if maps is not None:
        return as_mirror_maps(maps)
  return None
