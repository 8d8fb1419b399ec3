"""The standing skill beside the walking policy (agents/standing.py)."""
import collections
import os

import dm_env
import numpy as np
import pytest

import agents
from agents import checkpoint
from agents import standing

LAYOUT = [["walker/robot_state", 35], ["command", 3], ["gait", 4], ["clock", 4]]
SHIPPED = os.path.join(os.path.dirname(__file__), os.pardir, "controllers", "blind")


class Constant:
  """Acts with one constant; counts its resets."""

  def __init__(self, value, task_options=None, layout=LAYOUT):
    self.value = value
    self.task_options = dict(task_options or {})
    self.metadata = {"observation_layout": layout}
    self.config = None
    self.deterministic = True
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
  # A flat observation finds the command through the layout.
  assert actions(controller, [zero, (0, 0.2, 0), zero], flat=True) == [1, 2, 2]


def test_networks_that_disagree_are_refused():
  with pytest.raises(ValueError, match="task options"):
    standing.StandWalkController(Constant(2.0), Constant(1.0, {"stand_gait": True}))
  with pytest.raises(ValueError, match="different observations"):
    standing.StandWalkController(Constant(2.0), Constant(1.0, layout=LAYOUT[:2]))


def test_attach_writes_a_manifest_that_a_swapped_file_breaks(tmp_path):
  source = os.path.join(SHIPPED, "standing", "checkpoint.npz")
  manifest = standing.attach(str(tmp_path), source, "test")
  assert manifest["sha256"] == checkpoint.file_sha256(source)
  assert standing.read_manifest(str(tmp_path))["path"] == os.path.join(
      str(tmp_path), os.path.join("standing", "checkpoint.npz"))
  with open(os.path.join(tmp_path, os.path.join("standing", "checkpoint.npz")), "ab") as f:
    f.write(b"x")
  with pytest.raises(checkpoint.CheckpointError, match="replaced"):
    standing.read_manifest(str(tmp_path))
  assert standing.read_manifest(str(tmp_path / "elsewhere")) is None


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


def _standing_actions(controller, steps=25, **task_options):
  import cassie_suite  # pylint: disable=import-outside-toplevel
  env = cassie_suite.load("blind", command=(0.0, 0.0, 0.0), seed=11, **task_options)
  ts, out = env.reset(), []
  controller.reset()
  for _ in range(steps):
    out.append(controller.act(ts))
    ts = env.step(out[-1])
  return np.array(out)


def test_a_standing_skill_is_widened_for_a_walker_that_sees_more(tmp_path):
  directory = str(tmp_path / "blind")
  os.makedirs(os.path.join(directory, "standing"))
  manifest = standing.read_manifest(SHIPPED)
  source = manifest["path"]
  standing.attach(directory, source)
  before = agents.load_controller(os.path.dirname(source))
  walker = {"observation_layout": LAYOUT[:1] + [["walker/heading_frame_velocity", 3]] + LAYOUT[1:],
            "task_overrides": {"observe_velocity": True, "min_reward": 0.4}}
  # A walker that sees less cannot have it: refused, nothing changed.
  with pytest.raises(checkpoint.CheckpointError, match="'gait'"):
    standing.fit_to_walker(directory, {"observation_layout": [x for x in LAYOUT if x[0] != "gait"]})
  assert standing.read_manifest(directory)["sha256"] == manifest["sha256"]
  assert standing.fit_to_walker(directory, walker) == ["walker/heading_frame_velocity"]
  widened = standing.read_manifest(directory)  # its recorded sha256 is the new file's
  assert widened["widened_from"]["sha256"] == manifest["sha256"]
  assert standing.fit_to_walker(directory, walker) == []  # already fits
  after = agents.load_controller(os.path.join(directory, "standing"))
  assert after.task_options == {"observe_velocity": True}
  # Zero weights on the velocity: the same actions on the same episode.
  np.testing.assert_allclose(_standing_actions(after, observe_velocity=True),
                             _standing_actions(before), rtol=1e-5, atol=1e-6)
