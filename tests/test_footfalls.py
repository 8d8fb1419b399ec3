"""Footfall detection on synthetic contact-force series with known events."""
import math

import numpy as np
import pytest

from protocols.trials import geometry, footfalls

DT = 0.02
GAP = geometry.Apparatus("gap", near_edge_x=0.0, far_edge_x=0.3)
BRIDGE = geometry.Apparatus("bridge", 0.0, 1.5, walkway_y=(-0.1, 0.1))


def _series(left, right, positions=None):
  """Times, (T, 2) forces, (T, 2, 3) positions and (T, 2) toe x."""
  forces = np.stack([left, right], axis=1).astype(float)
  t = len(forces)
  times = np.arange(t) * DT
  if positions is None:
    positions = np.zeros((t, 2, 3))
    positions[:, :, 0] = -2.0
  toe_x = positions[:, :, 0] + 0.05
  return times, forces, positions, toe_x


def test_hysteresis_touchdown_above_50_liftoff_below_20():
  left = [0, 30, 60, 40, 25, 15, 0, 55, 55]
  right = [0] * 9
  events = footfalls.detect(*_series(left, right), GAP)
  assert [(f.foot, f.touchdown_time, f.liftoff_time) for f in events[:1]] == [
      ("left", 2 * DT, 5 * DT)]
  assert events[1].touchdown_time == pytest.approx(7 * DT)
  assert math.isnan(events[1].liftoff_time)  # still down at the end
  assert len(events) == 2


def test_bounce_between_thresholds_is_one_contact():
  left = [0, 60, 45, 21, 60, 45, 10]
  events = footfalls.detect(*_series(left, [0] * 7), GAP)
  assert len(events) == 1
  assert events[0].liftoff_time == pytest.approx(6 * DT)


def test_thresholds_are_strict():
  # Exactly 50 N is not a touchdown; exactly 20 N is not a lift-off.
  assert footfalls.detect(*_series([0, 50, 50, 0], [0] * 4), GAP) == []
  events = footfalls.detect(*_series([0, 51, 20, 20, 19], [0] * 5), GAP)
  assert events[0].liftoff_time == pytest.approx(4 * DT)


def test_force_vectors_use_their_magnitude():
  times, _, positions, toe_x = _series([0] * 3, [0] * 3)
  forces = np.zeros((3, 2, 3))
  forces[1, 0] = [30, 40, 0]  # |f| = 50: not yet
  forces[2, 0] = [0, 0, 51]
  events = footfalls.detect(times, forces, positions, toe_x, GAP)
  assert [f.touchdown_time for f in events] == [pytest.approx(2 * DT)]


def test_contacts_in_the_first_tenth_of_a_second_are_initial_and_time_ordered():
  left = [300, 300, 0, 0, 0, 0, 0, 0, 300, 300]
  right = [0, 0, 0, 0, 0, 300, 0, 300, 300, 0]  # settles at 0.1 s, steps at 0.14 s
  events = footfalls.detect(*_series(left, right), GAP)
  assert [(f.foot, f.touchdown_time, f.initial) for f in events] == [
      ("left", 0.0, True), ("right", pytest.approx(0.1), True),
      ("right", pytest.approx(0.14), False), ("left", pytest.approx(0.16), False)]


def test_position_toe_and_surface_are_taken_at_touchdown():
  left = [0, 100, 100, 0]
  positions = np.zeros((4, 2, 3))
  positions[:, 0] = [[0.0, 0, 0], [0.1, 0.02, -0.01], [0.2, 0, 0], [0.3, 0, 0]]
  times, forces, _, toe_x = _series(left, [0] * 4, positions)
  (event,) = footfalls.detect(times, forces, positions, toe_x, GAP)
  assert (event.x, event.y, event.z) == (0.1, 0.02, -0.01)
  assert event.toe_x == pytest.approx(0.15)
  assert event.surface == "pit"


def _footfall(x, t, foot="left", y=0.0):
  return footfalls.Footfall(foot, t, t + 0.3, x, y, 0.0, x + 0.05,
                            str(GAP.surface_at(x, y)))


def test_labels_last_before_and_first_beyond_the_edge():
  steps = [_footfall(x, t) for x, t in [(-1.0, 1), (-0.6, 2), (-0.2, 3), (0.5, 4), (0.9, 5)]]
  labelled = footfalls.label(steps)
  assert [f.label for f in labelled] == [
      "", "", footfalls.LAST_BEFORE_EDGE, footfalls.FIRST_ON_OR_BEYOND, ""]
  assert [f.steps_from_edge for f in labelled] == [-3, -2, -1, 1, 2]
  assert footfalls.find(labelled, footfalls.LAST_BEFORE_EDGE).x == -0.2


def test_a_later_step_back_onto_the_approach_does_not_move_the_label():
  steps = [_footfall(x, t) for x, t in [(-0.4, 1), (0.1, 2), (-0.1, 3)]]
  labelled = footfalls.label(steps)
  assert footfalls.find(labelled, footfalls.LAST_BEFORE_EDGE).touchdown_time == 1
  assert footfalls.find(labelled, footfalls.FIRST_ON_OR_BEYOND).surface == "pit"


def test_no_step_beyond_the_edge_labels_only_if_the_pelvis_got_there():
  steps = [_footfall(x, t) for x, t in [(-1.0, 1), (-0.6, 2)]]
  assert all(f.label == "" and f.steps_from_edge is None for f in footfalls.label(steps))
  labelled = footfalls.label(steps, pelvis_reached_edge=True)
  assert [f.label for f in labelled] == ["", footfalls.LAST_BEFORE_EDGE]
  assert [f.steps_from_edge for f in labelled] == [-2, -1]


def test_bridge_surfaces():
  assert BRIDGE.surface_at(0.5, 0.05) == "obstacle"
  assert BRIDGE.surface_at(0.5, 0.2) == "pit"
  assert BRIDGE.surface_at(1.5, 0.2) == "landing"


def test_bad_thresholds_raise():
  with pytest.raises(ValueError):
    footfalls.Thresholds(touchdown=20, liftoff=50)
