"""The study's measures, each defined once.

Inputs are a trial's pelvis trajectory (Trajectory), its labelled footfalls
(footfalls.detect) and its apparatus (geometry.Apparatus). Every speed is
an average forward speed: the pelvis's displacement along +x (the direction
of travel, towards and across the obstacle) divided by the time it took.
A measure that a trial cannot supply (the robot fell before the edge, never
got on the obstacle, ...) is NaN.

- success rate per level: the fraction of trials whose outcome is
  'success' (outcomes.py), with a Wilson score interval; the refusal rate
  likewise of 'refused' (the labs' no-go; every other outcome is a go).
- speed on or over the obstacle:
  slope and bridge (several steps on it): from the moment the pelvis
    crosses the near edge until it crosses the far edge (or the trial ends,
    if it never does), times interpolated between samples.
  drop-off and gap (one step crosses them): the crossing step, from the
    touchdown of the last footfall before the near edge to the touchdown of
    the first footfall on or beyond it.
  A slope steeper than about 86 deg has a region shorter than
  MIN_REGION_LENGTH and is a drop in all but name, so it is measured as a
  drop-off is.
- approach speed: the last two steps before the obstacle, from the
  touchdown of the footfall two before the last footfall before the edge to
  the touchdown of that last footfall.
- last-step placement: toe_x of the last footfall before the near edge
  minus near_edge_x; signed along +x, negative = the toe is before the
  edge. The toe is the foot's leading point (the walker's toe site, the end
  of the foot capsule's axis; the capsule's surface reaches 2 cm further).
- step lengths: the last STEP_LENGTHS steps before the obstacle; a step is
  from one footfall to the next (normally of the other foot), its length the
  +x distance between the two foot centres at touchdown. step_length_1 ends
  at the last footfall before the edge, step_length_2 one step earlier, ...
- crossing step length: the same for the crossing step (last footfall
  before the edge to the first on or beyond it).
"""
import dataclasses
import math

import numpy as np

from protocols.trials import footfalls as footfalls_lib

MIN_REGION_LENGTH = 0.1  # m
STEP_LENGTHS = 3
APPROACH_STEPS = 2
# Columns a trial row carries, in order.
COLUMNS = ("speed_on_obstacle", "approach_speed", "last_step_placement",
           "crossing_step_length") + tuple(f"step_length_{i}" for i in range(1, STEP_LENGTHS + 1))
Z_95 = 1.959963984540054


@dataclasses.dataclass(frozen=True)
class Trajectory:
  """Pelvis positions over a trial: times (T,) in s, pelvis (T, 3) in m."""
  times: np.ndarray
  pelvis: np.ndarray

  @property
  def x(self):
    return np.asarray(self.pelvis)[:, 0]


# --- Success rate. -------------------------------------------------------------

def wilson_interval(successes, trials, z=Z_95):
  """Wilson score interval (lo, hi) for a binomial proportion; (nan, nan) if
  trials == 0. Unlike the normal approximation it stays inside [0, 1] and is
  sensible at 0 or n successes, which are common at the easy and hard ends."""
  if trials <= 0:
    return math.nan, math.nan
  p = successes / trials
  denominator = 1 + z * z / trials
  centre = (p + z * z / (2 * trials)) / denominator
  half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
  return max(0.0, centre - half), min(1.0, centre + half)


@dataclasses.dataclass(frozen=True)
class Rate:
  rate: float
  lo: float
  hi: float
  successes: int
  trials: int


def success_rate(outcomes, z=Z_95):
  """Rate of 'success' among `outcomes` (strings), with its Wilson interval."""
  return outcome_rate(outcomes, "success", z)


def outcome_rate(outcomes, wanted, z=Z_95):
  """Rate of outcome `wanted` (e.g. 'refused') among `outcomes`, with its
  Wilson interval; Rate.successes counts the `wanted` ones."""
  outcomes = list(outcomes)
  k, n = sum(o == wanted for o in outcomes), len(outcomes)
  lo, hi = wilson_interval(k, n, z)
  return Rate(k / n if n else math.nan, lo, hi, k, n)


# --- Speeds. ------------------------------------------------------------------

def _x_at(trajectory, t):
  return float(np.interp(t, trajectory.times, trajectory.x))


def span_speed(trajectory, t0, t1):
  """Average forward speed of the pelvis between times t0 < t1."""
  if not t1 > t0:
    return math.nan
  return (_x_at(trajectory, t1) - _x_at(trajectory, t0)) / (t1 - t0)


def _first_crossing(times, x, level, after=-math.inf):
  """Interpolated time x first reaches `level` at or after time `after`."""
  for i in range(1, len(x)):
    if times[i] < after:
      continue
    if x[i - 1] < level <= x[i]:
      return times[i - 1] + (level - x[i - 1]) / (x[i] - x[i - 1]) * (times[i] - times[i - 1])
  return None


def region_speed(trajectory, x0, x1):
  """Average forward speed while the pelvis is over [x0, x1] (see module)."""
  times, x = np.asarray(trajectory.times, float), trajectory.x
  t_enter = _first_crossing(times, x, x0)
  if t_enter is None:
    return math.nan
  t_exit = _first_crossing(times, x, x1, after=t_enter)
  if t_exit is None:  # ended over the region: up to the last sample
    t_exit = times[-1]
    distance = min(x[-1], x1) - x0
  else:
    distance = x1 - x0
  return distance / (t_exit - t_enter) if t_exit > t_enter else math.nan


def crossing_step_speed(trajectory, footfalls):
  last = footfalls_lib.find(footfalls, footfalls_lib.LAST_BEFORE_EDGE)
  first = footfalls_lib.find(footfalls, footfalls_lib.FIRST_ON_OR_BEYOND)
  if last is None or first is None:
    return math.nan
  return span_speed(trajectory, last.touchdown_time, first.touchdown_time)


def speed_on_obstacle(trajectory, footfalls, apparatus):
  """Average speed on (slope, bridge) or over (drop-off, gap) the obstacle."""
  region = apparatus.far_edge_x - apparatus.near_edge_x
  if apparatus.kind in ("slope", "bridge") and region >= MIN_REGION_LENGTH:
    return region_speed(trajectory, apparatus.near_edge_x, apparatus.far_edge_x)
  return crossing_step_speed(trajectory, footfalls)


def _last_index(footfalls):
  return next((i for i, f in enumerate(footfalls)
               if f.label == footfalls_lib.LAST_BEFORE_EDGE), None)


def approach_speed(trajectory, footfalls, steps=APPROACH_STEPS):
  """Average speed of the last `steps` steps before the obstacle."""
  k = _last_index(footfalls)
  if k is None or k < steps:
    return math.nan
  return span_speed(trajectory, footfalls[k - steps].touchdown_time, footfalls[k].touchdown_time)


# --- Placement and step lengths. ---------------------------------------------

def last_step_placement(footfalls, apparatus):
  """Toe of the last footfall before the edge minus the near edge (m, +x)."""
  last = footfalls_lib.find(footfalls, footfalls_lib.LAST_BEFORE_EDGE)
  return math.nan if last is None else last.toe_x - apparatus.near_edge_x


def last_step_lengths(footfalls, count=STEP_LENGTHS):
  """[step_length_1, ..., step_length_count] (m); NaN where steps are missing."""
  k = _last_index(footfalls)
  lengths = []
  for i in range(count):
    end = None if k is None else k - i
    ok = end is not None and end - 1 >= 0
    lengths.append(footfalls[end].x - footfalls[end - 1].x if ok else math.nan)
  return lengths


def crossing_step_length(footfalls):
  last = footfalls_lib.find(footfalls, footfalls_lib.LAST_BEFORE_EDGE)
  first = footfalls_lib.find(footfalls, footfalls_lib.FIRST_ON_OR_BEYOND)
  return math.nan if last is None or first is None else first.x - last.x


def trial_measures(trajectory, footfalls, apparatus):
  """Every per-trial measure, keyed by COLUMNS."""
  values = dict(
      speed_on_obstacle=speed_on_obstacle(trajectory, footfalls, apparatus),
      approach_speed=approach_speed(trajectory, footfalls),
      last_step_placement=last_step_placement(footfalls, apparatus),
      crossing_step_length=crossing_step_length(footfalls))
  for i, length in enumerate(last_step_lengths(footfalls), start=1):
    values[f"step_length_{i}"] = length
  return {c: float(values[c]) for c in COLUMNS}


# --- Intervals for the continuous measures. -----------------------------------

def bootstrap_mean_interval(values, rng, resamples=1000, level=0.95):
  """(mean, lo, hi): percentile bootstrap interval of the mean of the finite
  `values`; NaNs if there are none. `rng` is a numpy Generator (the figure
  seeds it, so intervals are reproducible)."""
  values = np.asarray(values, float)
  values = values[np.isfinite(values)]
  if values.size == 0:
    return math.nan, math.nan, math.nan
  means = values[rng.integers(0, values.size, (resamples, values.size))].mean(axis=1)
  tail = (1 - level) / 2 * 100
  lo, hi = np.percentile(means, [tail, 100 - tail])
  return float(values.mean()), float(lo), float(hi)
