"""Each measure on scripted trajectories and footfall lists with known answers."""
import math

import numpy as np
import pytest

from protocols.trials import geometry, footfalls, measures

DT = 0.02
SLOPE = geometry.Apparatus("slope", 0.0, 1.2, landing_height=-0.9)
GAP = geometry.Apparatus("gap", 0.0, 0.3)
STEEP = geometry.Apparatus("slope", 0.0, 0.05, landing_height=-1.4)


def _trajectory(pieces, x0=-3.0):
  """Pelvis moving along +x at piecewise-constant speeds [(duration, v)]."""
  times, x = [0.0], [x0]
  for duration, speed in pieces:
    for _ in range(int(round(duration / DT))):
      times.append(times[-1] + DT)
      x.append(x[-1] + speed * DT)
  pelvis = np.zeros((len(x), 3))
  pelvis[:, 0], pelvis[:, 2] = x, 0.9
  return measures.Trajectory(np.array(times), pelvis)


def _steps(xs_and_times, apparatus_=GAP):
  """Labelled footfalls at (x, touchdown time), alternating feet."""
  steps = [footfalls.Footfall(("left", "right")[i % 2], t, t + 0.3, x, 0.0, 0.0, x + 0.07,
                              str(apparatus_.surface_at(x, 0.0)))
           for i, (x, t) in enumerate(xs_and_times)]
  return footfalls.label(steps)


def test_wilson_interval_known_values():
  assert measures.wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
  lo, hi = measures.wilson_interval(0, 10)
  assert lo == 0.0 and hi == pytest.approx(3.8415 / 13.8415, abs=1e-4)
  assert measures.wilson_interval(10, 10)[1] == pytest.approx(1.0)
  assert all(math.isnan(v) for v in measures.wilson_interval(0, 0))


def test_success_rate_counts_only_success():
  rate = measures.success_rate(["success", "fall", "success", "timeout"])
  assert (rate.rate, rate.successes, rate.trials) == (0.5, 2, 4)
  assert rate.lo < 0.5 < rate.hi


def test_slope_speed_is_the_speed_while_over_the_region():
  # 0.8 m/s to the edge, 0.4 m/s over the 1.2 m slope (3 s), 0.8 m/s after.
  trajectory = _trajectory([(4.0, 0.8), (3.0, 0.4), (2.0, 0.8)], x0=-3.2)
  assert measures.speed_on_obstacle(trajectory, [], SLOPE) == pytest.approx(0.4, abs=1e-6)


def test_region_speed_interpolates_crossings_between_samples():
  # Edge crossed between samples: x0 = -3.01, constant 0.8 m/s.
  trajectory = _trajectory([(10.0, 0.8)], x0=-3.01)
  assert measures.region_speed(trajectory, 0.0, 1.2) == pytest.approx(0.8, abs=1e-6)


def test_region_speed_when_the_trial_ends_over_the_region():
  trajectory = _trajectory([(4.0, 0.8), (1.5, 0.4)], x0=-3.2)  # ends at x = 0.6
  assert measures.region_speed(trajectory, 0.0, 1.2) == pytest.approx(0.4, abs=1e-6)
  short = _trajectory([(2.0, 0.8)])  # never reaches the edge
  assert math.isnan(measures.region_speed(short, 0.0, 1.2))


def test_gap_speed_is_the_crossing_step():
  # 0.8 m/s until t = 3.0, 0.6 m/s from 3.0 to 3.5, then 0.8 again.
  trajectory = _trajectory([(3.0, 0.8), (0.5, 0.6), (2.0, 0.8)])
  steps = _steps([(-0.9, 2.0), (-0.5, 2.5), (-0.1, 3.0), (0.4, 3.5)])
  assert measures.speed_on_obstacle(trajectory, steps, GAP) == pytest.approx(0.6, abs=1e-6)
  assert measures.crossing_step_length(steps) == pytest.approx(0.5)


def test_a_near_vertical_slope_is_measured_like_a_drop():
  trajectory = _trajectory([(3.0, 0.8), (0.5, 0.3), (2.0, 0.8)])
  steps = _steps([(-0.9, 2.0), (-0.5, 2.5), (-0.1, 3.0), (0.4, 3.5)], STEEP)
  assert measures.speed_on_obstacle(trajectory, steps, STEEP) == pytest.approx(0.3, abs=1e-6)


def test_approach_speed_is_over_the_last_two_steps():
  trajectory = _trajectory([(2.0, 0.8), (0.8, 0.5), (3.0, 0.8)])
  steps = _steps([(-1.5, 1.6), (-1.2, 2.0), (-0.9, 2.4), (-0.6, 2.8), (0.4, 3.2)])
  assert measures.approach_speed(trajectory, steps) == pytest.approx(0.5, abs=1e-6)
  too_few = _steps([(-0.6, 2.4), (-0.3, 2.8), (0.4, 3.2)])
  assert math.isnan(measures.approach_speed(trajectory, too_few))


def test_last_step_placement_is_toe_minus_near_edge():
  steps = _steps([(-0.6, 1.0), (-0.14, 1.4), (0.4, 1.8)])  # toe = x + 0.07
  assert measures.last_step_placement(steps, GAP) == pytest.approx(-0.07)
  straddle = _steps([(-0.6, 1.0), (-0.03, 1.4), (0.4, 1.8)])  # toe over the edge
  assert measures.last_step_placement(straddle, GAP) == pytest.approx(0.04)
  assert math.isnan(measures.last_step_placement(_steps([(-2.0, 1.0)]), GAP))


def test_last_step_lengths():
  steps = _steps([(-1.3, 1.0), (-0.95, 1.4), (-0.6, 1.8), (-0.3, 2.2), (0.5, 2.6)])
  assert measures.last_step_lengths(steps) == pytest.approx([0.3, 0.35, 0.35])
  fourth = measures.last_step_lengths(steps, count=4)
  assert math.isnan(fourth[3])


def test_trial_measures_has_every_column_and_nans_when_undefined():
  values = measures.trial_measures(_trajectory([(1.0, 0.8)]), [], GAP)
  assert tuple(values) == measures.COLUMNS
  assert all(math.isnan(v) for v in values.values())


def test_bootstrap_interval():
  rng = np.random.default_rng(0)
  assert measures.bootstrap_mean_interval([0.7] * 5 + [math.nan], rng) == pytest.approx(
      (0.7, 0.7, 0.7))
  assert all(math.isnan(v) for v in measures.bootstrap_mean_interval([math.nan], rng))
  sample = np.random.default_rng(1).normal(1.0, 0.2, 400)
  mean, lo, hi = measures.bootstrap_mean_interval(sample, rng)
  assert lo < mean < hi
  assert hi - lo == pytest.approx(2 * 1.96 * sample.std() / 20, rel=0.2)
