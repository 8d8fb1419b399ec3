"""Outcome definitions on constructed states."""
import math

from protocols import geometry, outcomes

DROP = geometry.Apparatus("dropoff", 0.0, 0.0, landing_height=-0.5)
BRIDGE = geometry.Apparatus("bridge", 0.0, 1.5, walkway_y=(-0.2, 0.2))
CRITERIA = outcomes.Criteria()


def _state(x, z=0.9, support=0.0, t=1.0, tilt_deg=0.0, contact=""):
  return outcomes.State(t, (x, 0.1, z), math.cos(math.radians(tilt_deg)), support, contact)


def test_walking_on_is_undecided():
  assert outcomes.judge(_state(-1.0), DROP, CRITERIA, 15.0) is None


def test_pelvis_low_above_the_local_support_is_a_fall():
  ending = outcomes.judge(_state(0.5, z=0.05, support=-0.5), DROP, CRITERIA, 15.0)
  assert (ending.outcome, ending.reason, ending.surface) == ("fall", "pelvis_low", "landing")
  assert (ending.x, ending.z, ending.time) == (0.5, 0.05, 1.0)
  # The same height is fine over the lower landing... only if 0.6 m above it.
  assert outcomes.judge(_state(0.5, z=0.15, support=-0.5), DROP, CRITERIA, 15.0) is None


def test_upper_body_contact_is_a_fall_and_names_the_body():
  ending = outcomes.judge(_state(-0.5, contact="left-hip-pitch-geom"), DROP, CRITERIA, 15.0)
  assert (ending.outcome, ending.reason, ending.detail) == (
      "fall", "body_contact", "left-hip-pitch-geom")


def test_success_needs_one_metre_beyond_the_far_edge_and_upright():
  assert outcomes.judge(_state(2.49), BRIDGE, CRITERIA, 15.0) is None
  ending = outcomes.judge(_state(2.5), BRIDGE, CRITERIA, 15.0)
  assert (ending.outcome, ending.reason) == ("success", "crossed")
  assert outcomes.judge(_state(2.5, tilt_deg=40), BRIDGE, CRITERIA, 15.0) is None


def test_a_fall_beats_success_and_success_beats_the_time_limit():
  ending = outcomes.judge(_state(3.0, z=0.3), BRIDGE, CRITERIA, 15.0)
  assert ending.outcome == "fall"
  assert outcomes.judge(_state(3.0, t=15.0), BRIDGE, CRITERIA, 15.0).outcome == "success"


def test_time_limit():
  ending = outcomes.judge(_state(0.7, t=15.0), BRIDGE, CRITERIA, 15.0)
  assert (ending.outcome, ending.reason, ending.surface) == ("timeout", "time_limit", "obstacle")
  assert outcomes.judge(_state(0.7, t=14.98), BRIDGE, CRITERIA, 15.0) is None


def test_task_endings_and_definitions():
  assert outcomes.task_ending(_state(0.0), DROP, 0.0).outcome == "fall"
  assert outcomes.task_ending(_state(0.0), DROP, 1.0).outcome == "timeout"
  definitions = outcomes.definitions(CRITERIA)
  assert definitions["criteria"]["fall_height"] == 0.6
  assert set(definitions["end_reasons"].values()) == set(outcomes.OUTCOMES)
