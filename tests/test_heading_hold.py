"""The heading hold around a blind controller (agents/controllers/heading_hold.py)."""
import collections
import dataclasses
import json
import os
import shutil

import dm_env
import numpy as np
import pytest

import agents
from agents.controllers import checkpoint
from agents import evaluate
from agents.controllers import heading_hold

LAYOUT = [["walker/robot_state", 35], ["command", 3], ["gait", 4], ["clock", 4]]
SHIPPED = os.path.join(os.path.dirname(__file__), os.pardir, "controllers", "blind")
UPRIGHT = np.array([1.0, 0.0, 0.0, 0.0])


class Recorder:
  """Records what it is shown; acts with zeros."""

  def __init__(self, layout=LAYOUT):
    self.observation_names = [name for name, _ in layout]
    self.task_options = {"stand_gait": True}
    self.seen = []

  def reset(self):
    pass

  def act(self, timestep):
    self.seen.append(timestep.observation)
    return np.zeros(10)


def timestep(command, sideways, first=False):
  state = np.zeros(35)
  state[:4] = UPRIGHT
  obs = collections.OrderedDict([
      ("walker/robot_state", state),
      ("walker/heading_frame_velocity", np.array([0.8, sideways, 0])),
      ("command", np.array(command, float)), ("gait", np.zeros(4)), ("clock", np.zeros(4))])
  return dm_env.restart(obs) if first else dm_env.transition(0.0, obs)


def yaw_of(quaternion):
  w, x, y, z = quaternion
  return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def test_drifting_left_it_is_told_it_faces_left_by_the_feedback_law():
  inner = Recorder()
  gains = heading_hold.Gains(velocity_gain=2.0, offset_gain=3.0, window_steps=4, max_trim=0.1)
  hold = heading_hold.HeadingHoldController(inner, gains)
  assert hold.task_options == {"stand_gait": True, "observe_velocity": True}
  velocities = [0.01, 0.03, 0.02, 0.04, 0.05, 0.0]
  for i, v in enumerate(velocities):
    hold.act(timestep((0.8, 0, 0), v, first=i == 0))
    window = velocities[max(0, i - 3):i + 1]
    want = 2.0 * np.mean(window) + 3.0 * 0.02 * sum(velocities[:i + 1])
    assert hold.trim == pytest.approx(want)
    seen = inner.seen[-1]
    assert yaw_of(seen["walker/robot_state"][:4]) == pytest.approx(want)
    np.testing.assert_array_equal(seen["walker/robot_state"][4:], 0)
  # The turn is about the world's vertical: a pitched pelvis keeps its pitch.
  pitched = timestep((0.8, 0, 0), 0.0)
  pitched.observation["walker/robot_state"][:4] = [np.cos(0.1), 0.0, np.sin(0.1), 0.0]
  hold.act(pitched)
  w, x, y, z = inner.seen[-1]["walker/robot_state"][:4]
  c, s = np.cos(hold.trim / 2), np.sin(hold.trim / 2)
  np.testing.assert_allclose([w, x, y, z], [c * np.cos(0.1), -s * np.sin(0.1),
                                            c * np.sin(0.1), s * np.cos(0.1)], atol=1e-12)
  # A large drift is clipped to max_trim.
  for _ in range(3):
    hold.act(timestep((0.8, 0, 0), 0.5))
  assert hold.trim == pytest.approx(0.1)


def test_it_restarts_on_a_new_command_and_leaves_other_commands_alone():
  inner = Recorder()
  hold = heading_hold.HeadingHoldController(inner)
  for i in range(20):
    hold.act(timestep((0.8, 0, 0), 0.05, first=i == 0))
  assert hold.trim > 0.05
  hold.act(timestep((0.5, 0, 0), 0.0))  # new straight command: offset from zero
  assert hold.trim == 0.0
  for command in ((0.8, 0, 0.3), (0.8, 0.2, 0), (0, 0, 0)):
    hold.act(timestep(command, 0.3))
    assert hold.trim == 0.0
    np.testing.assert_array_equal(inner.seen[-1]["walker/robot_state"][:4], UPRIGHT)


def test_bad_input_is_refused():
  hold = heading_hold.HeadingHoldController(Recorder())
  obs = timestep((0.8, 0, 0), 0.0, first=True)
  del obs.observation["walker/heading_frame_velocity"]
  with pytest.raises(ValueError, match="observe_velocity"):
    hold.act(obs)
  for bad in ({"velocity_gain": -1.0}, {"window_steps": 2.5}, {"max_trim": True}, {"gain": 1}):
    with pytest.raises(ValueError, match="heading hold"):
      heading_hold.Gains.from_dict(bad)


def _hold_directory(directory, gains):
  """A controller directory: the shipped walking network in a heading hold."""
  from agents.controllers import composition  # pylint: disable=import-outside-toplevel
  os.makedirs(directory)
  shutil.copy(os.path.join(SHIPPED, "checkpoint.npz"), directory)
  root = {"kind": "network", "file": "checkpoint.npz"}
  if gains is not None:
    root = {"kind": "heading_hold", "inner": root, "gains": gains}
  composition.write_spec(directory, {"root": root})
  return directory


@pytest.mark.slow
def test_a_directory_with_a_hold_loads_wrapped_and_bad_gains_are_named(tmp_path):
  gains = heading_hold.Gains(velocity_gain=1.5)
  directory = _hold_directory(str(tmp_path / "blind"), dataclasses.asdict(gains))
  controller = agents.load_controller(directory)
  assert isinstance(controller, heading_hold.HeadingHoldController)
  assert controller.gains == gains
  assert controller.describe()["gains"]["velocity_gain"] == 1.5
  assert controller.observation_names[-1] == heading_hold.VELOCITY
  # Its evaluation says which hold ran the episodes.
  evaluate.main([directory, "--episodes", "1", "--seconds", "0.1", "--bin-episodes", "1"])
  with open(os.path.join(directory, "evaluation.json")) as f:
    assert json.load(f)["composition"]["gains"] == dataclasses.asdict(gains)
  _hold_directory(str(tmp_path / "bad"), {"velocity_gain": "fast"})
  with pytest.raises(checkpoint.CheckpointError, match="velocity_gain"):
    agents.load_controller(str(tmp_path / "bad"))


def _offset_after(controller, seconds=12.0, seed=1001):
  import cassie_suite  # pylint: disable=import-outside-toplevel
  env = cassie_suite.load("blind", command=(0.8, 0, 0), time_limit=seconds, seed=seed,
                          **controller.task_options)
  ts = env.reset()
  walker = env.task.walker
  start, heading = walker.pelvis_position(env.physics)[:2].copy(), env.task.heading
  while not ts.last():
    ts = env.step(controller.act(ts))
  assert env.task.end_reason == "time_limit"
  d = walker.pelvis_position(env.physics)[:2] - start
  return abs(-np.sin(heading) * d[0] + np.cos(heading) * d[1])


@pytest.mark.slow
@pytest.mark.shipped
def test_the_hold_keeps_the_walking_policy_on_its_line(tmp_path):
  free = _offset_after(agents.load_controller(os.path.join(SHIPPED, "checkpoint.npz")))
  held = _offset_after(agents.load_controller(
      _hold_directory(str(tmp_path / "held"), dataclasses.asdict(heading_hold.Gains()))))
  # Seed 1001, 12 s: free 0.29 m, held 0.05 m (the shipped policy, stage 9).
  assert held < 0.1 and held < free / 3, (held, free)
