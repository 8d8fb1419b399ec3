"""The one place observations are flattened into the policy's input vector.

The world hands out an OrderedDict of 1-D float arrays; the policy sees their
concatenation in the dict's order. Keeping the order (and the names) is what
lets a checkpoint refuse an environment that lacks part of its observation
(a controller picks its own names out of a dict that may hold more).
"""

import collections
from typing import Mapping

import numpy as np

from cassie_suite.tasks import privileged


def flatten_observation(observation) -> np.ndarray:
  """Concatenates an observation dict's values, in order, into float32."""
  if isinstance(observation, Mapping):
    parts = [np.asarray(v, dtype=np.float32).ravel()
             for v in observation.values()]
    if not parts:
      return np.zeros((0,), np.float32)
    return np.concatenate(parts)
  return np.asarray(observation, dtype=np.float32).ravel()


def observation_layout(observation_spec) -> 'collections.OrderedDict[str, int]':
  """Maps each observation name to its flattened size, in the spec's order."""
  if isinstance(observation_spec, Mapping):
    return collections.OrderedDict(
        (name, int(np.prod(spec.shape)))
        for name, spec in observation_spec.items())
  return collections.OrderedDict(
      observation=int(np.prod(observation_spec.shape)))


def observation_size(observation_spec) -> int:
  """The length of the flattened observation vector."""
  return sum(observation_layout(observation_spec).values())


def split_privileged(layout):
  """(the actor's layout, the size of the critic's privileged values).

  The world's privileged observation (an asymmetric critic's) must come last,
  so that the actor reads a prefix of the flat observation.
  """
  layout = collections.OrderedDict(layout)
  names = list(layout)
  if privileged.NAME not in layout:
    return layout, 0
  if names[-1] != privileged.NAME:
    raise ValueError(f'the observation {privileged.NAME!r} must come last, got the order {names}')
  size = layout.pop(privileged.NAME)
  return layout, size
