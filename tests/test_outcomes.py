"""Outcome definitions on constructed states."""
import math

from protocols.trials import geometry, outcomes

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


GAP = geometry.Apparatus("gap", 0.0, 0.5)
STILL = CRITERIA.still_speed * CRITERIA.still_time  # m of advance a refusal stays under


def _still(x, advance, t=5.0, tilt_deg=0.0, z=0.9):
  return outcomes.State(t, (x, 0.0, z), math.cos(math.radians(tilt_deg)), 0.0, "", advance)


def test_standing_still_before_the_near_edge_is_a_refusal():
  ending = outcomes.judge(_still(-0.3, 0.0), GAP, CRITERIA, 15.0)
  assert (ending.outcome, ending.reason, ending.surface) == (
      "refused", "stopped_before_edge", "approach")
  assert outcomes.judge(_still(-0.3, -0.4), GAP, CRITERIA, 15.0).outcome == "refused"  # backing
  # Walking on, however slowly above the limit, or too young a trial: undecided.
  assert outcomes.judge(_still(-0.3, STILL + 1e-6), GAP, CRITERIA, 15.0) is None
  assert outcomes.judge(_still(-0.3, math.inf), GAP, CRITERIA, 15.0) is None
  assert outcomes.State(1.0, (0, 0, 0.9), 1.0, 0.0).advance == math.inf


def test_standing_still_on_or_past_the_edge_or_tilted_is_not_a_refusal():
  assert outcomes.judge(_still(0.0, 0.0), GAP, CRITERIA, 15.0) is None  # on the edge
  assert outcomes.judge(_still(0.2, 0.0), GAP, CRITERIA, 15.0) is None  # over the gap
  assert outcomes.judge(_still(-0.3, 0.0, tilt_deg=40), GAP, CRITERIA, 15.0) is None
  # A fall is a fall, still or not.
  assert outcomes.judge(_still(-0.3, 0.0, z=0.5), GAP, CRITERIA, 15.0).reason == "pelvis_low"


def test_at_the_time_limit_short_of_the_edge_is_a_refusal_past_it_a_timeout():
  # Moving (advance over the limit) but never arriving.
  ending = outcomes.judge(_still(-1.0, 1.0, t=15.0), GAP, CRITERIA, 15.0)
  assert (ending.outcome, ending.reason) == ("refused", "no_arrival")
  ending = outcomes.judge(_still(0.7, 1.0, t=15.0), BRIDGE, CRITERIA, 15.0)
  assert (ending.outcome, ending.reason) == ("timeout", "time_limit")
  ending = outcomes.judge(_still(-1.0, 1.0, t=15.0, tilt_deg=40), GAP, CRITERIA, 15.0)
  assert (ending.outcome, ending.reason) == ("timeout", "time_limit")


def test_go_is_every_outcome_but_a_refusal():
  assert [outcomes.is_go(o) for o in outcomes.OUTCOMES] == [True, True, False, True]
  assert {r for r, o in outcomes.END_REASONS.items() if o == "refused"} == {
      "stopped_before_edge", "no_arrival"}


def test_the_stand_still_window_in_control_steps():
  assert CRITERIA.still_time == 2.0 and CRITERIA.still_speed == 0.1
  assert CRITERIA.still_steps(0.02) == 100
  assert outcomes.Criteria(still_time=0.05).still_steps(0.02) == 3  # at least still_time
  assert set(outcomes.ADDED_CRITERIA) <= set(CRITERIA.as_dict())
