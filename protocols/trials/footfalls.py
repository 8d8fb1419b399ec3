"""Footfalls: touchdown and lift-off of each foot, from contact forces.

A foot is in contact once the magnitude of the net contact force on it rises
above TOUCHDOWN_N and stays in contact until the force falls below
LIFTOFF_N. The gap between the two thresholds (hysteresis) keeps the small
bounces of a landing foot from counting as extra steps. Cassie weighs
33.3 kg (327 N): 50 N is about 15 % of body weight, far above the swing
foot's own weight and inertia (the foot body is 0.15 kg), and 20 N is
about 6 %. Forces are sampled once per control step (50 Hz), so event
times have 20 ms resolution.

A contact that begins within INITIAL_WINDOW of the trial's start is the
standing pose settling onto the ground, not a step: it is flagged
`initial` (the world starts Cassie with her feet just touching, so the
force builds up over the first control steps).

Each footfall records where the foot was at touchdown: the foot's centre
(the walker's foot site, used for surfaces and step lengths) and the x of
its leading point, the toe (used for placement relative to an edge).

Two footfalls are singled out, relative to the apparatus's near edge:
  last_before_edge: the last footfall on the approach before the first
    footfall that is not on the approach. If no footfall ever leaves the
    approach, the last approach footfall, but only if the pelvis reached the
    near edge (the robot got to the obstacle); otherwise none.
  first_on_or_beyond: the first footfall that is not on the approach
    (obstacle, landing or pit).
`steps_from_edge` counts footfalls from the edge: -1 for the last before,
-2 for the one before it, ...; +1 for the first on or beyond, +2, ...
"""
import dataclasses
import math
from typing import List, Optional

import numpy as np

TOUCHDOWN_N = 50.0
LIFTOFF_N = 20.0
INITIAL_WINDOW = 0.1  # s
FEET = ("left", "right")
LAST_BEFORE_EDGE = "last_before_edge"
FIRST_ON_OR_BEYOND = "first_on_or_beyond"


@dataclasses.dataclass(frozen=True)
class Thresholds:
  """Hysteresis thresholds on the contact-force magnitude (N)."""
  touchdown: float = TOUCHDOWN_N
  liftoff: float = LIFTOFF_N

  def __post_init__(self):
    if not 0 <= self.liftoff < self.touchdown:
      raise ValueError("need 0 <= liftoff < touchdown")


@dataclasses.dataclass(frozen=True)
class Footfall:
  """One touchdown of one foot.

  Attributes:
    foot: 'left' or 'right'.
    touchdown_time: s since the trial's start.
    liftoff_time: s; NaN if the foot was still down when the trial ended.
    x, y, z: foot centre (walker foot site) at touchdown, world frame (m).
    toe_x: x of the foot's leading point (toe site) at touchdown (m).
    surface: surface under the foot centre (geometry.SURFACES).
    initial: True for a contact that began within INITIAL_WINDOW of the
      start (the standing pose settling), which is not a step.
    label: LAST_BEFORE_EDGE, FIRST_ON_OR_BEYOND or ''.
    steps_from_edge: see the module docstring; None where undefined.
  """
  foot: str
  touchdown_time: float
  liftoff_time: float
  x: float
  y: float
  z: float
  toe_x: float
  surface: str
  initial: bool = False
  label: str = ""
  steps_from_edge: Optional[int] = None


def detect(times, forces, foot_positions, toe_x, apparatus, thresholds=Thresholds(),
           pelvis_reached_edge=False) -> List[Footfall]:
  """Finds every footfall of both feet, in order of touchdown, labelled.

  Args:
    times: (T,) sample times (s).
    forces: (T, 2) contact-force magnitude per foot (N), or (T, 2, 3)
      force vectors (their norm is used).
    foot_positions: (T, 2, 3) foot centres (world, m).
    toe_x: (T, 2) x of each foot's toe (world, m).
    apparatus: a geometry.Apparatus, to name the surfaces.
    thresholds: Thresholds.
    pelvis_reached_edge: whether the pelvis ever reached the near edge
      (see the module docstring).
  """
  times = np.asarray(times, float)
  forces = np.asarray(forces, float)
  if forces.ndim == 3:
    forces = np.linalg.norm(forces, axis=-1)
  positions = np.asarray(foot_positions, float)
  toe_x = np.asarray(toe_x, float)
  events = []
  for foot_index, foot in enumerate(FEET):
    for start, stop in _contact_intervals(forces[:, foot_index], thresholds):
      px, py, pz = positions[start, foot_index]
      events.append(dict(
          foot=foot, touchdown_time=float(times[start]),
          liftoff_time=float(times[stop]) if stop is not None else math.nan,
          x=float(px), y=float(py), z=float(pz), toe_x=float(toe_x[start, foot_index]),
          surface=str(apparatus.surface_at(px, py)),
          initial=bool(times[start] - times[0] <= INITIAL_WINDOW)))
  events.sort(key=lambda e: (e["touchdown_time"], FEET.index(e["foot"])))
  return label(list(Footfall(**e) for e in events), pelvis_reached_edge)


def _contact_intervals(force, thresholds):
  """(touchdown index, lift-off index or None) pairs for one foot."""
  intervals, down_at = [], None
  for i, f in enumerate(force):
    if down_at is None and f > thresholds.touchdown:
      down_at = i
    elif down_at is not None and f < thresholds.liftoff:
      intervals.append((down_at, i))
      down_at = None
  if down_at is not None:
    intervals.append((down_at, None))
  return intervals


def edge_indices(footfalls, pelvis_reached_edge=False):
  """(index of the last footfall before the edge, index of the first on or
  beyond it) in `footfalls`; either may be None. See the module docstring."""
  first = next((i for i, f in enumerate(footfalls) if f.surface != "approach"), None)
  before = range(first) if first is not None else range(len(footfalls))
  last = next((i for i in reversed(before) if footfalls[i].surface == "approach"), None)
  if first is None and not pelvis_reached_edge:
    last = None
  return last, first


def label(footfalls, pelvis_reached_edge=False):
  """Returns `footfalls` with label and steps_from_edge filled in."""
  last, first = edge_indices(footfalls, pelvis_reached_edge)
  labelled = []
  for i, f in enumerate(footfalls):
    name, count = "", None
    if last is not None:  # then first, if any, is last + 1
      count = i - last - 1 if i <= last else i - last
    elif first is not None:  # no approach footfall came before it: first == 0
      count = i - first + 1
    if i == last:
      name = LAST_BEFORE_EDGE
    elif i == first:
      name = FIRST_ON_OR_BEYOND
    labelled.append(dataclasses.replace(f, label=name, steps_from_edge=count))
  return labelled


def find(footfalls, name):
  """The footfall labelled `name`, or None."""
  return next((f for f in footfalls if f.label == name), None)
