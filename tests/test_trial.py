"""One trial: stops when decided, measures what the scene did; world if present."""
import dataclasses
import math

import dm_env
import numpy as np
import pytest

from protocols.trials import geometry, controllers, fake_world, procedures, trial

GAP = geometry.Apparatus("gap", 0.0, 0.2)


class StandingScene:
  """Stands still, both feet down; optionally the environment ends at a step."""

  control_timestep = 0.02
  apparatus = GAP

  def __init__(self, end_at=None, discount=0.0):
    self._end_at, self._discount = end_at, discount

  def begin(self, spec):
    self._steps, self._x = 0, -spec.start_distance
    return dm_env.restart({})

  def step(self, action):
    assert np.shape(action) == (10,)
    self._steps += 1
    if self._steps == self._end_at:
      return dm_env.termination(0.0, {}) if self._discount == 0 else dm_env.truncation(0.0, {})
    return dm_env.transition(0.0, {})

  def sample(self):
    feet = np.array([[self._x, 0.1, 0.0], [self._x, -0.1, 0.0]])
    return trial.Sample(self._steps * 0.02, np.array([self._x, 0.0, 0.9]), 1.0, 0.0,
                        np.array([300.0, 300.0]), feet, feet[:, 0] + 0.06)


def _spec(procedure, **changes):
  return dataclasses.replace(procedure.trial(0, 0), **changes)


def test_a_standing_robot_short_of_the_edge_at_the_time_limit_is_refused():
  procedure = procedures.get("gaps", levels=1, trials=1)
  result = trial.run_trial(StandingScene(), controllers.ZeroController(),
                           _spec(procedure, time_limit=1.0), procedure, "zero")
  # 1 s is shorter than the stand-still window: it ends at the limit.
  assert (result.ending.outcome, result.ending.reason) == ("refused", "no_arrival")
  assert result.control_steps == 50
  assert [f.initial for f in result.footfalls] == [True, True]
  assert math.isnan(result.measures["speed_on_obstacle"])


def test_a_robot_standing_still_before_the_edge_is_refused_after_the_window():
  procedure = procedures.get("gaps", levels=1, trials=1)
  result = trial.run_trial(StandingScene(), controllers.ZeroController(),
                           _spec(procedure, time_limit=15.0), procedure, "zero")
  assert (result.ending.outcome, result.ending.reason) == ("refused", "stopped_before_edge")
  assert result.ending.time == procedure.criteria.still_time == 2.0
  assert result.control_steps == 100


def test_the_judge_sees_the_pelvis_advance_over_the_window():
  feet = np.zeros((2, 3))
  samples = [trial.Sample(trial.control_time(i, 0.02), np.array([0.05 * i, 0.0, 0.9]), 1.0,
                          0.0, np.zeros(2), feet, np.zeros(2)) for i in range(6)]
  assert trial._state(samples[:3], 3).advance == math.inf  # too young
  assert trial._state(samples, 3).advance == pytest.approx(0.15)


def test_the_environment_ending_first_is_recorded():
  procedure = procedures.get("gaps", levels=1, trials=1)
  result = trial.run_trial(StandingScene(end_at=3), controllers.ZeroController(),
                           procedure.trial(0, 0), procedure)
  assert (result.ending.outcome, result.ending.reason, result.control_steps) == (
      "fall", "task_terminated", 3)
  result = trial.run_trial(StandingScene(end_at=3, discount=1.0), controllers.ZeroController(),
                           procedure.trial(0, 0), procedure)
  assert result.ending.reason == "task_time_limit"


def test_a_trial_stops_as_soon_as_it_succeeds():
  procedure = procedures.get("gaps", levels=2, trials=1)
  spec = procedure.trial(0, 0)  # d = 0: the stand-in walks across
  result = trial.run_trial(fake_world.make_scene(procedure, 0), controllers.ZeroController(),
                           spec, procedure, "zero")
  assert result.ending.outcome == "success"
  # Pelvis from -start at 0.8 m/s; success at x >= far edge (0) + 1 m.
  expected = math.ceil((spec.start_distance + 1.0) / 0.8 / 0.02 - 1e-9)
  assert result.control_steps == expected
  assert result.measures["approach_speed"] == pytest.approx(0.8)
  assert result.controller == "zero"


def test_a_trial_replays_exactly_from_its_spec():
  procedure = procedures.get("bridges", levels=3, trials=2)
  scene = fake_world.make_scene(procedure, 1)
  first = [trial.run_trial(scene, controllers.ZeroController(), procedure.trial(1, t), procedure)
           for t in range(2)]
  alone = trial.run_trial(fake_world.make_scene(procedure, 1), controllers.ZeroController(),
                          procedure.trial(1, 1), procedure)
  assert dataclasses.replace(alone, wall_time=0) == dataclasses.replace(first[1], wall_time=0)


def _world_scene(procedure, level):
  """The world's scene, or a skip naming what the world does not offer yet."""
  cassie_suite = pytest.importorskip("cassie_suite")
  try:
    return trial.make_world_scene(procedure, level)
  except (ValueError, TypeError, AttributeError) as error:
    pytest.skip(f"the world cannot host {procedure.apparatus} trials yet: {error}")


def test_a_world_trial_starts_where_asked_and_replays():
  procedure = dataclasses.replace(procedures.get("gaps", levels=3, trials=2), time_limit=1.0)
  scene = _world_scene(procedure, 1)
  spec = procedure.trial(1, 1)
  scene.begin(spec)
  pelvis = scene.sample().pelvis
  assert pelvis[0] == pytest.approx(scene.apparatus.near_edge_x - spec.start_distance, abs=1e-6)
  assert pelvis[1] == pytest.approx(scene.apparatus.centre_y + spec.lateral_offset, abs=1e-6)
  zero = controllers.ZeroController()
  in_run = [trial.run_trial(scene, zero, procedure.trial(1, t), procedure) for t in (0, 1)][1]
  alone = trial.run_trial(_world_scene(procedure, 1), zero, spec, procedure)
  assert dataclasses.replace(alone, wall_time=0) == dataclasses.replace(in_run, wall_time=0)
  assert in_run.ending.outcome in ("fall", "timeout")
  assert in_run.footfalls and in_run.footfalls[0].initial


def test_one_world_scene_serves_every_level_as_a_scene_compiled_for_it():
  """A scene compiled for level 0 runs a level-2 trial exactly as a scene
  compiled for level 2 does, and reports level 2's apparatus."""
  procedure = dataclasses.replace(procedures.get("gaps", levels=3, trials=1), time_limit=1.0)
  shared = _world_scene(procedure, 0)
  assert shared.serves_every_level
  zero = controllers.ZeroController()
  trial.run_trial(shared, zero, procedure.trial(0, 0), procedure)
  spec = procedure.trial(2, 0)
  reused = trial.run_trial(shared, zero, spec, procedure)
  own = trial.run_trial(_world_scene(procedure, 2), zero, spec, procedure)
  assert dataclasses.replace(reused, wall_time=0) == dataclasses.replace(own, wall_time=0)
  assert shared.apparatus == own.apparatus
  assert shared.apparatus.far_edge_x > shared.apparatus.near_edge_x  # a gap, not level 0's


def test_a_world_scene_runs_the_task_with_the_controllers_interface_options():
  procedure = dataclasses.replace(procedures.get("slopes", levels=3, trials=2), time_limit=1.0)
  plain = _world_scene(procedure, 0)
  seeing = trial.make_world_scene(procedure, 0, "blind", {"observe_velocity": True})
  seeing.begin(procedure.trial(0, 0))
  plain.begin(procedure.trial(0, 0))
  assert "walker/heading_frame_velocity" in seeing.env.reset().observation
  assert "walker/heading_frame_velocity" not in plain.env.reset().observation


@pytest.mark.shipped
def test_a_controller_that_stands_still_in_the_world_is_refused_not_fallen():
  """scripted:stand (the shipped standing skill) before a gap: it stays up
  and in place, so the trial ends 'refused' once the stand-still window has passed."""
  procedure = dataclasses.replace(procedures.get("gaps", levels=1, trials=1), time_limit=3.0)
  pytest.importorskip("cassie_suite")
  (ref,) = controllers.resolve(["scripted:stand"])
  stand = controllers.load(ref)
  scene = trial.make_world_scene(procedure, 0, controllers.task_name(stand),
                                 controllers.task_options(stand))
  result = trial.run_trial(scene, stand, procedure.trial(0, 0), procedure, ref.name)
  ending = result.ending
  assert (ending.outcome, ending.reason, ending.surface) == (
      "refused", "stopped_before_edge", "approach")
  assert ending.time == procedure.criteria.still_time
  assert ending.z - scene.apparatus.approach_height > 0.8  # standing, not sagging
  spec = procedure.trial(0, 0)
  assert abs(ending.x - (scene.apparatus.near_edge_x - spec.start_distance)) < 0.05
  assert all(f.initial for f in result.footfalls)  # no step taken


def test_times_are_control_steps_times_the_timestep():
  assert trial.control_time(298, 0.02) == 5.96
  assert repr(trial.control_time(298, 0.02)) == "5.96"
  assert sum([0.02] * 298) != 5.96  # what a float sum of sub-steps gives
  assert trial.control_time(0, 0.02) == 0.0


def _touching(parts):
  feet = np.zeros((2, 3))
  return [trial.Sample(trial.control_time(i, 0.02), np.zeros(3), 1.0, 0.0, np.zeros(2), feet,
                       np.zeros(2), stumble_contact=p) for i, p in enumerate(parts)]


def test_stumbles_count_contact_onsets_and_the_first_one():
  none = trial.count_stumbles(_touching(["", "", ""]))
  assert none.count == 0 and math.isnan(none.first_time) and none.first_part == ""
  s = trial.count_stumbles(_touching(["", "left-shin", "left-shin", "", "right-tarsus", ""]))
  assert (s.count, s.first_time, s.first_part) == (2, 0.02, "left-shin")
