"""A blind controller with a standing skill beside its walking policy.

The public Cassie framework trains standing as its own task (StandEnv)
apart from the clock-driven walk. Here the walking policy never learnt to
stand: it walks off at ~0.8 m/s on a zero command, and a million samples
of command training did not change that (docs/training_log.md, stages 18 and 19).
An earlier stage of the same curriculum does stand (stage 1: 20 s, drift
2 cm), so a controller directory can carry that network as its standing
skill, and the controller picks one per episode:

- an episode that starts on a zero command stands, with the standing
  network, until the first non-zero command; the walking network then
  takes over, from a fresh LSTM state as at an episode's start, and keeps
  the episode;
- an episode that starts on any other command walks throughout: the
  standing network cannot catch a walking robot (it fell within 0.6 s in
  each of 4 tries of a switch at 5 s), so a zero command mid-walk is left
  to the walking network.

In a controller.json: {"kind": "stand_walk", "walk": ..., "stand": ...}
(`agents.controllers.composition`).
"""

import collections.abc

import numpy as np

from agents import core


class StandWalkController(core.Wrapper):
  """Stands on a zero command from an episode's start, else walks.

  Attributes:
    walk: the walking controller.
    stand: the standing controller.
    mode: 'stand' or 'walk' in the current episode (None before its first step).
  """

  def __init__(self, walk, stand):
    if walk.task_options != stand.task_options:
      raise ValueError(f'the standing network runs with task options {stand.task_options}, '
                       f'the walking one with {walk.task_options}: they must agree')
    if walk.observation_names != stand.observation_names:
      raise ValueError(f'the standing network reads {stand.observation_names}, the walking '
                       f'one {walk.observation_names}: they must read the same')
    super().__init__(walk, stand)
    self.walk = walk
    self.stand = stand
    self.mode = None

  def reset(self) -> None:
    super().reset()
    self.mode = None

  def describe(self) -> dict:
    return {'kind': 'stand_walk', 'walk': self.walk.describe(),
            'stand': self.stand.describe()}

  def act(self, timestep) -> np.ndarray:
    if not isinstance(timestep.observation, collections.abc.Mapping):
      raise ValueError('the standing skill needs a dict observation (it reads the command)')
    standing_command = not np.any(timestep.observation['command'])
    if self.mode is None or timestep.first():
      self.reset()
      self.mode = 'stand' if standing_command else 'walk'
    elif self.mode == 'stand' and not standing_command:
      self.walk.reset()  # it starts as at an episode's start: from rest, fresh state
      self.mode = 'walk'
    return (self.stand if self.mode == 'stand' else self.walk).act(timestep)
