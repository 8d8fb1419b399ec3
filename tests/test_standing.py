"""The standing skill beside the walking policy (agents/controllers/standing.py)."""
import collections
import os

import dm_env
import numpy as np
import pytest

import agents
from agents.controllers import standing

LAYOUT = [["walker/robot_state", 35], ["command", 3], ["gait", 4], ["clock", 4]]
SHIPPED = os.path.join(os.path.dirname(__file__), os.pardir, "controllers", "blind")


class Constant:
  """Acts with one constant; counts its resets."""

  def __init__(self, value, task_options=None, layout=LAYOUT):
    self.value = value
    self.task_options = dict(task_options or {})
    self.observation_names = [name for name, _ in layout]
    self.resets = 0

  def reset(self):
    self.resets += 1

  def act(self, timestep):
    return np.full(10, self.value)


def timesteps(commands, flat=False):
  for i, command in enumerate(commands):
    obs = collections.OrderedDict([("walker/robot_state", np.zeros(35)),
                                   ("command", np.array(command, float)),
                                   ("gait", np.zeros(4)), ("clock", np.zeros(4))])
    if flat:
      obs = np.concatenate(list(obs.values()))
    yield dm_env.restart(obs) if i == 0 else dm_env.transition(0.0, obs)


def actions(controller, commands, flat=False):
  return [controller.act(ts)[0] for ts in timesteps(commands, flat)]


def test_stands_from_a_zero_start_until_the_first_command_then_walks_for_good():
  walk, stand = Constant(2.0), Constant(1.0)
  controller = standing.StandWalkController(walk, stand)
  zero, go = (0, 0, 0), (0.8, 0, 0)
  resets = walk.resets
  assert actions(controller, [zero, zero, go, go, zero, zero]) == [1, 1, 2, 2, 2, 2]
  # The walking network starts fresh when it takes over.
  assert walk.resets > resets and controller.mode == "walk"
  # A new episode on a zero command stands again; one on a command walks throughout.
  assert actions(controller, [zero, zero]) == [1, 1]
  assert actions(controller, [go, zero, zero, go]) == [2, 2, 2, 2]
  with pytest.raises(ValueError, match="dict observation"):
    actions(controller, [zero], flat=True)


def test_networks_that_disagree_are_refused():
  with pytest.raises(ValueError, match="task options"):
    standing.StandWalkController(Constant(2.0), Constant(1.0, {"stand_gait": True}))
  with pytest.raises(ValueError, match="read the same"):
    standing.StandWalkController(Constant(2.0), Constant(1.0, layout=LAYOUT[:2]))


@pytest.mark.slow
@pytest.mark.shipped
def test_the_shipped_blind_controller_stands_on_zero_and_walks_on_a_command():
  import cassie_suite  # pylint: disable=import-outside-toplevel
  controller = agents.load_controller(SHIPPED)
  # The shipped directory wraps it in a turning skill and a heading hold.
  stand_walk = controller.inner.straight
  assert isinstance(stand_walk, standing.StandWalkController)
  for command, moved in (((0.0, 0.0, 0.0), (0.0, 0.05)), ((0.8, 0.0, 0.0), (1.0, 3.0))):
    env = cassie_suite.load("blind", command=command, time_limit=3.0, seed=7,
                            **controller.task_options)
    ts = env.reset()
    start = env.task.walker.pelvis_position(env.physics)[:2].copy()
    while not ts.last():
      ts = env.step(controller.act(ts))
    assert env.task.end_reason == "time_limit"
    distance = np.linalg.norm(env.task.walker.pelvis_position(env.physics)[:2] - start)
    assert moved[0] <= distance <= moved[1], (command, distance)
    assert stand_walk.mode == ("stand" if command[0] == 0 else "walk")
