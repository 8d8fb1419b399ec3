"""A turning skill beside the straight walker.

The shipped walking policy (stage 9) falls within 2-4 s of a turn command;
a fine-tune of it on turn commands (stage 28) turns, but walks faster and
off its heading when told to walk straight (BUILD_NOTES, stages 24-29).
So a controller directory can carry the turning network as a skill:

- while the turn command is non-zero the turning network acts, otherwise
  the straight walker (with its own standing skill) does;
- both see every step, so the one handed the robot has a warm LSTM state
  (the hand-over held in 8 of 8 tries of 5 s straight, 5 s turning at
  +-0.3 rad/s, 5 s straight).

Layout: DIR/turning.json names DIR/turning/checkpoint.npz and its sha256
(`standing.attach(..., skill='turning')` writes both).
"""

import collections.abc

import numpy as np

SKILL = 'turning'


class TurnWalkController:
  """The straight walker, with a turning network for turn commands.

  Attributes:
    straight: the controller for every command without a turn.
    turning: the controller for turn commands.
    mode: 'turn' or 'straight' at the last step.
  """

  def __init__(self, straight, turning, manifest=None):
    for name in set(straight.task_options) & set(turning.task_options):
      if straight.task_options[name] != turning.task_options[name]:
        raise ValueError(f'the turning network runs with {name}={turning.task_options[name]!r}, '
                         f'the straight one with {straight.task_options[name]!r}')
    self.straight = straight
    self.turning = turning
    self._manifest = dict(manifest or {})
    self.mode = None

  @property
  def config(self):
    return self.straight.config

  @property
  def metadata(self) -> dict:
    return dict(self.straight.metadata, turning=self._manifest)

  @property
  def deterministic(self) -> bool:
    return self.straight.deterministic

  @property
  def task_options(self) -> dict:
    return {**self.straight.task_options, **self.turning.task_options}

  def reset(self) -> None:
    self.straight.reset()
    self.turning.reset()
    self.mode = None

  def act(self, timestep) -> np.ndarray:
    if not isinstance(timestep.observation, collections.abc.Mapping):
      raise ValueError('the turning skill needs a dict observation (it reads the command)')
    # Each picks its own observations out of the dict (`Controller`).
    straight = self.straight.act(timestep)
    turning = self.turning.act(timestep)
    self.mode = 'turn' if timestep.observation['command'][2] != 0 else 'straight'
    return turning if self.mode == 'turn' else straight
