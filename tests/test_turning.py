"""The turning skill beside the straight walker (agents/controllers/turning.py)."""
import collections
import os

import dm_env
import numpy as np
import pytest

import agents
from agents.controllers import heading_hold
from agents.controllers import standing
from agents.controllers import turning

SHIPPED = os.path.join(os.path.dirname(__file__), os.pardir, "controllers", "blind")


class Counter:
  """Acts with one constant; counts its steps and resets."""

  def __init__(self, value, task_options=None):
    self.value = value
    self.task_options = dict(task_options or {})
    self.observation_names = ["command"]
    self.steps = self.resets = 0

  def reset(self):
    self.resets += 1

  def act(self, timestep):
    self.steps += 1
    return np.full(10, self.value)


def step(command, first=False):
  obs = collections.OrderedDict(command=np.array(command, float))
  return dm_env.restart(obs) if first else dm_env.transition(0.0, obs)


def test_the_turning_network_acts_on_turn_commands_and_both_see_every_step():
  straight, turn = Counter(1.0), Counter(2.0, {"observe_velocity": True})
  controller = turning.TurnWalkController(straight, turn)
  commands = [(0.8, 0, 0), (0.8, 0, 0.3), (0.8, 0.2, 0), (0, 0, -0.1), (0, 0, 0)]
  actions = [controller.act(step(c, first=i == 0))[0] for i, c in enumerate(commands)]
  assert actions == [1.0, 2.0, 1.0, 2.0, 1.0]
  assert straight.steps == turn.steps == len(commands)  # warm, whoever acts
  assert controller.task_options == {"observe_velocity": True}
  assert controller.observation_names == ["command"]
  controller.reset()
  assert straight.resets == turn.resets == 1 and controller.mode is None
  with pytest.raises(ValueError, match="dict observation"):
    controller.act(dm_env.restart(np.zeros(3)))
  with pytest.raises(ValueError, match="stand_gait"):
    turning.TurnWalkController(Counter(1.0, {"stand_gait": True}),
                               Counter(2.0, {"stand_gait": False}))


def _turn_episode(controller, command=(0.8, 0.0, 0.3), seconds=5.0, seed=1001):
  import cassie_suite  # pylint: disable=import-outside-toplevel
  env = cassie_suite.load("blind", command=command, time_limit=seconds, seed=seed,
                          **controller.task_options)
  ts = env.reset()
  while not ts.last():
    ts = env.step(controller.act(ts))
  return env.task.end_reason


@pytest.mark.slow
@pytest.mark.shipped
def test_the_shipped_controller_turns_where_its_straight_walker_falls():
  controller = agents.load_controller(SHIPPED)
  assert isinstance(controller, heading_hold.HeadingHoldController)
  turn_walk = controller.inner
  assert isinstance(turn_walk, turning.TurnWalkController)
  assert isinstance(turn_walk.straight, standing.StandWalkController)
  assert _turn_episode(controller) == "time_limit" and turn_walk.mode == "turn"
  # The straight walker alone falls on the same command (stage 9: in 2-4 s).
  alone = agents.load_controller(os.path.join(SHIPPED, "checkpoint.npz"))
  assert _turn_episode(alone) in ("pelvis_low", "body_contact")
