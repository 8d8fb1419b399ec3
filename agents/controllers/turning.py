"""A turning skill beside the straight walker.

The shipped walking policy (stage 9) falls within 2-4 s of a turn command;
a fine-tune of it on turn commands (stage 28) turns, but walks faster and
off its heading when told to walk straight (docs/training_log.md, stages 24-29).
So a controller directory can carry the turning network as a skill:

- while the turn command is non-zero the turning network acts, otherwise
  the straight walker (with its own standing skill) does;
- both see every step, so the one handed the robot has a warm LSTM state
  (the hand-over held in 8 of 8 tries of 5 s straight, 5 s turning at
  +-0.3 rad/s, 5 s straight).

In a controller.json: {"kind": "turn_walk", "straight": ..., "turning": ...}
(`agents.controllers.composition`).
"""

import collections.abc

import numpy as np

from agents import core


class TurnWalkController(core.Wrapper):
  """The straight walker, with a turning network for turn commands.

  Attributes:
    straight: the controller for every command without a turn.
    turning: the controller for turn commands.
    mode: 'turn' or 'straight' at the last step.
  """

  def __init__(self, straight, turning):
    super().__init__(straight, turning)
    self.task_options  # pylint: disable=pointless-statement  # refuses a conflict now
    self.straight = straight
    self.turning = turning
    self.mode = None

  def reset(self) -> None:
    super().reset()
    self.mode = None

  def describe(self) -> dict:
    return {'kind': 'turn_walk', 'straight': self.straight.describe(),
            'turning': self.turning.describe()}

  def act(self, timestep) -> np.ndarray:
    if not isinstance(timestep.observation, collections.abc.Mapping):
      raise ValueError('the turning skill needs a dict observation (it reads the command)')
    # Each picks its own observations out of the dict (`NetworkController`).
    straight = self.straight.act(timestep)
    turning = self.turning.act(timestep)
    self.mode = 'turn' if timestep.observation['command'][2] != 0 else 'straight'
    return turning if self.mode == 'turn' else straight
