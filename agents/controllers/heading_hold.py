"""A heading hold around a blind controller: on a straight command it keeps
to the line it started on.

Why: the shipped walking policy crabs. Straight ahead at 0.8 m/s it moves
sideways at a steady 0.03-0.06 m/s with a yaw error of only 1-2 degrees,
the mark of its asymmetric gait, and drifts up to 1.1 m in 20 s; no reward
shaping, mirror cost or pelvis-velocity input tried in training straightened
it (docs/training_log.md, stages 10-27). The robot's state estimator reports the
pelvis velocity, so the fix is a feedback loop on it, outside the network:

- the sideways velocity off the commanded heading (the task option
  `observe_velocity`) is averaged over one gait cycle (35 control steps,
  0.7 s), which cancels the sway within each step, and summed into the
  sideways offset from the line since the straight command began;
- the policy is told that it faces `velocity_gain * average + offset_gain *
  offset` radians further left than it does (clipped to `max_trim`): its
  robot state gives the pelvis orientation relative to the commanded
  heading, so drifting left it is told it faces left, and turns right.

The hold acts only while the command is straight (forward non-zero, lateral
and turn zero) and starts afresh whenever the command changes; on any other
command the wrapped controller sees its observation unchanged.

In a controller.json: {"kind": "heading_hold", "inner": ..., "gains":
{"velocity_gain": ..., "offset_gain": ..., "window_steps": ..., "max_trim": ...}}
(`agents.controllers.composition`).
"""

import collections
import collections.abc
import dataclasses
import math

import numpy as np

from agents import core
from cassie_suite.tasks.walking import CONTROL_TIMESTEP
from cassie_suite.walkers import cassie as cassie_lib

VELOCITY = 'walker/heading_frame_velocity'


def _positive(value, name, integer=False):
  kind = int if integer else (int, float)
  if isinstance(value, bool) or not isinstance(value, kind) or not (
      math.isfinite(value) and value > 0):
    raise ValueError(f'heading hold {name} must be a {"whole " if integer else ""}'
                     f'number > 0, got {value!r}')
  return value


@dataclasses.dataclass(frozen=True)
class Gains:
  """The hold's feedback law.

  Attributes:
    velocity_gain: rad of heading trim per m/s of cycle-averaged sideways
      velocity.
    offset_gain: rad of heading trim per m of sideways offset.
    window_steps: control steps in the velocity average (35: one 0.7 s
      gait cycle).
    max_trim: the largest trim, rad.
  """
  velocity_gain: float = 2.0
  offset_gain: float = 2.0
  window_steps: int = 35
  max_trim: float = 0.1

  def __post_init__(self):
    for field in dataclasses.fields(self):
      _positive(getattr(self, field.name), field.name, integer=field.name == 'window_steps')

  @classmethod
  def from_dict(cls, spec):
    if not isinstance(spec, dict):
      raise ValueError(f'heading hold gains must be a dict, got {spec!r}')
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(spec) - set(names))
    if unknown:
      raise ValueError(f'unknown heading hold field(s) {unknown}; allowed: {names}')
    return cls(**spec)


def _straight(command):
  return command[0] != 0 and command[1] == 0 and command[2] == 0


class HeadingHoldController(core.Wrapper):
  """Wraps a controller in the heading hold.

  Attributes:
    inner: the wrapped controller.
    gains: the feedback law (`Gains`).
    trim: the heading trim given at the last step (rad).
  """

  def __init__(self, inner, gains=Gains()):
    super().__init__(inner)
    self.inner = inner
    self.gains = gains
    self.reset()

  @property
  def observation_names(self) -> list:
    # The hold reads the pelvis velocity, whether or not the policy does.
    return list(dict.fromkeys(super().observation_names + ['command', VELOCITY]))

  @property
  def task_options(self) -> dict:
    return {**super().task_options, 'observe_velocity': True}

  def describe(self) -> dict:
    return {'kind': 'heading_hold', 'gains': dataclasses.asdict(self.gains),
            'inner': self.inner.describe()}

  def reset(self) -> None:
    super().reset()
    self._restart(None)

  def _restart(self, command):
    self._command = command
    self._velocities = collections.deque(maxlen=self.gains.window_steps)
    self._offset = 0.0
    self.trim = 0.0

  def act(self, timestep) -> np.ndarray:
    observation = timestep.observation
    if not isinstance(observation, collections.abc.Mapping) or VELOCITY not in observation:
      raise ValueError(f'the heading hold needs a dict observation with {VELOCITY!r} (run the '
                       'task with observe_velocity=True: controller.task_options)')
    if timestep.first():
      self.reset()
    command = tuple(float(c) for c in observation['command'])
    if command != self._command:
      self._restart(command)
    # The velocity stays in: a network trained without it ignores it.
    observation = collections.OrderedDict(observation)
    sideways = float(observation[VELOCITY][1])
    if _straight(command):
      self._velocities.append(sideways)
      self._offset += sideways * CONTROL_TIMESTEP
      g = self.gains
      self.trim = float(np.clip(g.velocity_gain * np.mean(self._velocities)
                                + g.offset_gain * self._offset, -g.max_trim, g.max_trim))
      state = np.array(observation['walker/robot_state'], dtype=np.float64)
      state[:4] = cassie_lib.quat_multiply(cassie_lib.yaw_quaternion(self.trim), state[:4])
      observation['walker/robot_state'] = state
    return self.inner.act(timestep._replace(observation=observation))
