"""Probe controllers: framework_blind with its forward command held elsewhere.

  PYTHONPATH=tools python tools/level_success.py slopes \
      python:probe_controllers:framework_blind_slow --levels 10:18 --trials 20

What a constant change of the base's speed command does on the protocols'
own trials: the ceiling a learnt command offset (`--command-offset`) could
reach by speed alone. `framework_blind_slow` adds -0.3 m/s to the command
(0.5 m/s at the test's 0.8), `framework_blind_fast` +0.4 (1.2 m/s).
"""
import os

import numpy as np

from agents import core

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class ShiftedCommand(core.Wrapper):
  """`inner` acting as if its forward command (command[0]) were `shift` more."""

  def __init__(self, inner: core.Controller, shift: float):
    super().__init__(inner)
    self.inner, self.shift = inner, float(shift)

  def act(self, timestep):
    observation = dict(timestep.observation)
    command = np.array(observation['command'], np.float64)
    command[0] += self.shift
    observation['command'] = command
    return self.inner.act(timestep._replace(observation=observation))

  def describe(self) -> dict:
    return {'kind': 'shifted_command', 'shift': self.shift, 'inner': self.inner.describe()}


def _framework_blind(shift):
  import agents  # pylint: disable=import-outside-toplevel
  return ShiftedCommand(agents.load_controller(os.path.join(_ROOT, 'controllers',
                                                            'framework_blind')), shift)


def framework_blind_slow():
  return _framework_blind(-0.3)


def framework_blind_fast():
  return _framework_blind(0.4)
