"""How a trial ends: success, fall, refusal or time-out, defined in one place.

Checked after every control step, in this order (the first that holds ends
the trial at once):
  fall, 'pelvis_low': the pelvis is less than Criteria.fall_height above the
    support surface directly beneath it (the same 0.6 m as the walking
    task's termination).
  fall, 'body_contact': the pelvis, a hip or a thigh touches the terrain
    (the detail names the geom). Lower-leg contacts (shin, tarsus, heel
    spring, plantar rod) are stumbles, recorded per trial, not falls; both
    are defined once, in cassie_suite.tasks.termination, which the walking
    task's termination in training uses too.
  success, 'crossed': the pelvis is at least Criteria.success_distance
    beyond the far edge of the obstacle region, over the landing, and
    upright (pelvis z axis within Criteria.max_tilt_deg of vertical), within
    the time limit.
  refused, 'stopped_before_edge': the pelvis is before the near edge,
    upright, and has moved forward (+x) less than Criteria.still_speed x
    Criteria.still_time over the last Criteria.still_time s (State.advance):
    the robot stood, stepped in place or backed away instead of going on.
  refused, 'no_arrival': the time limit has passed with the pelvis upright
    and still before the near edge (the robot did not come to the obstacle, or
    came and backed away slowly enough to escape the stand-still rule).
  timeout, 'time_limit': the time limit has passed otherwise (the robot is
    on or past the obstacle, or tilted beyond Criteria.max_tilt_deg).
A refusal is the infant labs' no-go; success, fall and time-out are go
trials (the robot attempted the obstacle).
If the environment itself ends the episode before any of these (it should
not, as the protocols' time limit is shorter than the task's), the outcome
is 'fall' with reason 'task_terminated' when its discount is 0, otherwise
'timeout' with reason 'task_time_limit'.

Every ending records where and when: time (s), the pelvis's position, and
the surface under the pelvis.
"""
import dataclasses
import math

from cassie_suite.tasks import termination

OUTCOMES = ("success", "fall", "refused", "timeout")
END_REASONS = {
    "crossed": "success",
    "pelvis_low": "fall",
    "body_contact": "fall",
    "task_terminated": "fall",
    "stopped_before_edge": "refused",
    "no_arrival": "refused",
    "time_limit": "timeout",
    "task_time_limit": "timeout",
}
# Criteria added after results had been written (refusal, issue 32): a
# manifest entry without them was judged before they existed
# (protocols.trials.manifest reads it at their defaults).
ADDED_CRITERIA = ("still_time", "still_speed")


@dataclasses.dataclass(frozen=True)
class Criteria:
  """Thresholds of the outcome definitions (see the module docstring)."""
  # m beyond the far edge, over the landing (training counts the same).
  success_distance: float = termination.SUCCESS_DISTANCE
  max_tilt_deg: float = termination.MAX_TILT_DEG  # upright: pelvis z axis within this
  # m, pelvis above the support beneath it: the walking task's own threshold.
  fall_height: float = termination.MIN_PELVIS_HEIGHT
  # A refusal: less than still_speed x still_time of forward pelvis travel
  # in still_time s, before the near edge. 2 s is five to six steps of the
  # study's gait (and 1.6 m of walking at its 0.8 m/s command); 0.2 m in it
  # is under one step length. No study trial came near: the stance feet of
  # every one advanced at least 0.50 m in every 2 s before the edge
  # (tools/refusal_margin.py), so no success or fall there changes.
  still_time: float = 2.0  # s
  still_speed: float = 0.1  # m/s, mean forward speed over still_time

  def still_steps(self, control_timestep):
    """Control steps the stand-still window spans (at least still_time)."""
    return max(1, math.ceil(self.still_time / control_timestep - 1e-9))

  def as_dict(self):
    return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class State:
  """What the judge needs to know after one control step.

  Attributes:
    time: s since the trial started.
    pelvis: (x, y, z) world position (m).
    pelvis_up_z: z component of the pelvis's z axis (cosine of its tilt).
    support_height: z of the support surface directly beneath the pelvis.
    body_contact: name of an upper-body geom touching terrain (a fall), or ''.
    advance: m the pelvis moved along +x over the last Criteria.still_time
      s (negative backing away); inf while the trial is younger than that.
  """
  time: float
  pelvis: tuple
  pelvis_up_z: float
  support_height: float
  body_contact: str = ""
  advance: float = math.inf


@dataclasses.dataclass(frozen=True)
class Ending:
  outcome: str
  reason: str
  time: float
  x: float
  y: float
  z: float
  surface: str
  detail: str = ""


def is_go(outcome):
  """Whether a trial of `outcome` is a go (the robot attempted: success,
  fall or time-out), as the infant labs code it; a refusal is a no-go."""
  return outcome != "refused"


def _ending(reason, state, apparatus, detail=""):
  x, y, z = (float(v) for v in state.pelvis)
  return Ending(END_REASONS[reason], reason, float(state.time), x, y, z,
                str(apparatus.surface_at(x, y)), detail)


def judge(state, apparatus, criteria, time_limit):
  """The Ending decided by `state`, or None while the trial goes on."""
  x, y, z = state.pelvis
  if z - state.support_height < criteria.fall_height:
    return _ending("pelvis_low", state, apparatus)
  if state.body_contact:
    return _ending("body_contact", state, apparatus, state.body_contact)
  upright = termination.upright(state.pelvis_up_z, criteria.max_tilt_deg)
  beyond = termination.beyond_far_edge(x, apparatus.far_edge_x, criteria.success_distance)
  if (beyond and upright and state.time <= time_limit
      and apparatus.surface_at(x, y) == "landing"):
    return _ending("crossed", state, apparatus)
  before_edge = x < apparatus.near_edge_x
  if (before_edge and upright
      and state.advance < criteria.still_speed * criteria.still_time):
    return _ending("stopped_before_edge", state, apparatus)
  # Half a microsecond of slack: a time is control steps x the timestep.
  if state.time >= time_limit - 5e-7:
    return _ending("no_arrival" if before_edge and upright else "time_limit", state, apparatus)
  return None


def task_ending(state, apparatus, discount):
  """The Ending when the environment ended the episode on its own."""
  reason = "task_terminated" if discount == 0 else "task_time_limit"
  return _ending(reason, state, apparatus)


def definitions(criteria):
  """The outcome definitions as data, for every run's manifest."""
  return {
      "criteria": criteria.as_dict(),
      "order": ["pelvis_low", "body_contact", "crossed", "stopped_before_edge", "no_arrival",
                "time_limit"],
      "end_reasons": END_REASONS,
      "text": __doc__,
  }
