"""Left/right mirror maps of the walker, as the policy's mirror loss needs them.

The world provides `env.task.mirror_maps()` with `obs_perm, obs_sign,
act_perm, act_sign` and optionally `obs_offset`: the mirrored flat
observation is `obs[obs_perm] * obs_sign + obs_offset` and the mirrored action
`a[act_perm] * act_sign`. The offset exists because a mirrored clock shift is
1 - shift, not a signed copy of another input.
"""

import dataclasses
from typing import Optional

import numpy as np


@dataclasses.dataclass(frozen=True)
class MirrorMaps:
  """Index permutations, signs and an observation offset that mirror
  observations and actions."""
  obs_perm: np.ndarray
  obs_sign: np.ndarray
  act_perm: np.ndarray
  act_sign: np.ndarray
  obs_offset: Optional[np.ndarray] = None

  def __post_init__(self):
    if self.obs_offset is None:
      object.__setattr__(self, 'obs_offset',
                         np.zeros(np.shape(self.obs_sign), np.float32))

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
    if np.shape(self.obs_offset) != (observation_size,):
      raise ValueError(f'mirror map obs_offset has shape {np.shape(self.obs_offset)}, '
                       f'expected ({observation_size},)')


def mirror_observation(maps: MirrorMaps, observation):
  """The mirrored flat observation (numpy or jax arrays, any leading axes)."""
  return observation[..., maps.obs_perm] * maps.obs_sign + maps.obs_offset


def as_mirror_maps(maps) -> MirrorMaps:
  """Converts any object with the four attributes into `MirrorMaps`."""
  return MirrorMaps(
      obs_perm=np.asarray(maps.obs_perm, np.int32),
      obs_sign=np.asarray(maps.obs_sign, np.float32),
      act_perm=np.asarray(maps.act_perm, np.int32),
      act_sign=np.asarray(maps.act_sign, np.float32),
      obs_offset=(None if getattr(maps, 'obs_offset', None) is None
                  else np.asarray(maps.obs_offset, np.float32)))


def mirror_maps_of(env) -> Optional[MirrorMaps]:
  """The environment's mirror maps, or None where it does not define them."""
  for owner in (getattr(env, 'task', None), env):
    getter = getattr(owner, 'mirror_maps', None)
    if callable(getter):
      maps = getter()
      if maps is not None:
        return as_mirror_maps(maps)
  return None
