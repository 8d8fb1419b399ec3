"""A kinematic stand-in for the world: a scene that needs no physics.

It lets the runner, the tables and the figure be exercised quickly and
without cassie_suite: `python -m protocols.run slopes --controllers
scripted:zero --backend protocols.trials.fake_world:make_scene`. Its numbers mean
nothing about Cassie.

The stand-in walks straight at 0.8 m/s whatever the action, with alternating
footfalls every 0.4 s (0.5 s of stance, 300 N each) placed 0.16 m ahead of
the pelvis, feet 0.1 m either side of it. It falls (pelvis sinking 2 m/s)
when a foot lands in a pit, when it steps down more than 0.6 m, or when it
walks onto a slope steeper than 50 deg. Its apparatus follows the study's
maps with the near edge at x = 0; this copy of the maps is test scaffolding,
not the world's geometry.

Two other stand-ins test refusals (outcomes.py): make_standing_scene's
stands where it starts, both feet down; make_cautious_scene's walks as the
first does but, where that one would fall, stops STOP_BEFORE_EDGE before
the near edge and stands there.
"""
import math
import time

import dm_env
import numpy as np

from protocols.trials import geometry
from protocols.trials import trial as trial_lib

SPEED = 0.8
STEP_PERIOD = 0.4
STANCE = 0.5
STEP_AHEAD = 0.16
HALF_STANCE_WIDTH = 0.1
PELVIS_HEIGHT = 0.9
STANCE_FORCE = 300.0
MAX_STEP_DOWN = 0.6
MAX_SLOPE_DEG = 50.0
FALL_SPEED = 2.0
DT = 0.02
STOP_BEFORE_EDGE = 0.3  # m, pelvis before the near edge where the cautious one stops
BEHAVIOURS = ("walk", "stand", "cautious")


def study_apparatus(kind, d):
  """The study's apparatus at difficulty d, near edge at x = 0."""
  if kind == "slope":
    angle = math.radians(90.0 * d)
    return geometry.Apparatus("slope", 0.0, 1.5 * math.cos(angle),
                                   landing_height=-1.5 * math.sin(angle))
  if kind == "dropoff":
    return geometry.Apparatus("dropoff", 0.0, 0.0, landing_height=-1.5 * d)
  if kind == "gap":
    return geometry.Apparatus("gap", 0.0, 1.0 * d)
  half = (1.02 - 1.0 * d) / 2
  return geometry.Apparatus("bridge", 0.0, 1.5, walkway_y=(-half, half))


class FakeScene:
  """A scene (see protocols.trials.trial) driven by kinematics, not physics."""

  control_timestep = DT

  def __init__(self, kind, difficulty, delay=0.0, behaviour="walk"):
    if behaviour not in BEHAVIOURS:
      raise ValueError(f"behaviour must be one of {BEHAVIOURS}, got {behaviour!r}")
    self.apparatus = study_apparatus(kind, difficulty)
    self._delay = delay
    self._behaviour = behaviour

  def support_height(self, x, y):
    a = self.apparatus
    surface = a.surface_at(x, y)
    if surface == "approach":
      return a.approach_height
    if surface == "pit":
      return a.approach_height - 2.0
    if surface == "obstacle" and a.kind == "slope":
      run = a.far_edge_x - a.near_edge_x
      return a.approach_height + (a.landing_height - a.approach_height) * (x - a.near_edge_x) / run
    return a.approach_height if surface == "obstacle" else a.landing_height

  def begin(self, spec):
    if self._delay:
      time.sleep(self._delay)
    rng = np.random.default_rng(spec.seed)
    self._t, self._steps_taken = 0.0, 0
    self._x0 = self.apparatus.near_edge_x - spec.start_distance
    self._y = self.apparatus.centre_y + spec.lateral_offset
    self._phase = float(rng.uniform(0.0, STEP_PERIOD))
    self._jitter = rng.normal(0.0, 0.02, 64)
    self._fall_from = None  # (time, pelvis x, pelvis z) when a fall began
    self._steps = []  # (touchdown time, x, y) per footfall, alternating L, R
    self._stop_at = math.inf  # when it stops walking and stands, both feet down
    self._plan_steps()
    if self._behaviour == "stand":
      self._stand_from(0.0)
    elif self._behaviour == "cautious" and math.isfinite(self._fall_at):
      near = self.apparatus.near_edge_x - STOP_BEFORE_EDGE
      self._stand_from(max(0.0, (near - self._x0) / SPEED))
    return dm_env.restart({})

  def _stand_from(self, t):
    """Stops at time t: no fall, no footfall after it."""
    self._stop_at, self._fall_at = t, math.inf
    self._steps = [s for s in self._steps if s[0] < t]

  def _plan_steps(self):
    a = self.apparatus
    k, stepped_down = 0, False
    while True:
      t = self._phase + k * STEP_PERIOD
      x = self._x0 + SPEED * t + STEP_AHEAD + self._jitter[k % 64]
      y = self._y + (HALF_STANCE_WIDTH if k % 2 == 0 else -HALF_STANCE_WIDTH)
      self._steps.append((t, x, y))
      surface = a.surface_at(x, y)
      steep = a.kind == "slope" and a.natural_value > MAX_SLOPE_DEG and surface != "approach"
      drop = a.approach_height - self.support_height(x, y)
      if surface == "pit" or steep or (drop > MAX_STEP_DOWN and not stepped_down):
        self._fall_at = t
        return
      stepped_down = stepped_down or drop > 0.05
      if x > a.far_edge_x + 3.0:
        self._fall_at = math.inf
        return
      k += 1

  def step(self, action):
    del action
    self._steps_taken += 1
    self._t = trial_lib.control_time(self._steps_taken, DT)
    return dm_env.transition(0.0, {})

  def sample(self):
    t = self._t
    moving = min(t, self._fall_at, self._stop_at)
    x = self._x0 + SPEED * moving
    z = self.support_height(x, self._y) + PELVIS_HEIGHT
    if t > self._fall_at:
      z -= FALL_SPEED * (t - self._fall_at)
    forces = np.zeros(2)
    positions = np.zeros((2, 3))
    for foot in (0, 1):
      mine = [s for i, s in enumerate(self._steps) if i % 2 == foot]
      positions[foot] = (self._x0, self._y + (HALF_STANCE_WIDTH, -HALF_STANCE_WIDTH)[foot], 0.0)
      # Standing at the start until a little before each foot's first step.
      down = t < mine[0][0] - (STEP_PERIOD * 2 - STANCE) if mine else True
      for touchdown, sx, sy in mine:
        if touchdown <= t:
          positions[foot] = (sx, sy, self.support_height(sx, sy))
          down = t < touchdown + STANCE and touchdown <= self._fall_at
      forces[foot] = STANCE_FORCE if down or t >= self._stop_at else 0.0
    return trial_lib.Sample(
        time=t, pelvis=np.array([x, self._y, z]), pelvis_up_z=1.0,
        support_height=self.support_height(x, self._y), foot_force=forces,
        foot_position=positions, toe_x=positions[:, 0] + 0.06)


def make_scene(procedure, level_index, task_name="blind", task_options=None):
  del task_name, task_options
  return FakeScene(procedure.apparatus, float(procedure.difficulties[level_index]))


def make_standing_scene(procedure, level_index, task_name="blind", task_options=None):
  """As make_scene, but the stand-in stands where it starts (every trial a refusal)."""
  del task_name, task_options
  return FakeScene(procedure.apparatus, float(procedure.difficulties[level_index]),
                   behaviour="stand")


def make_cautious_scene(procedure, level_index, task_name="blind", task_options=None):
  """As make_scene, but the stand-in stops before what it would fall on."""
  del task_name, task_options
  return FakeScene(procedure.apparatus, float(procedure.difficulties[level_index]),
                   behaviour="cautious")


def make_slow_scene(procedure, level_index, task_name="blind", task_options=None):
  """As make_scene, but each trial takes 50 ms more (to be interrupted in tests)."""
  del task_name, task_options
  return FakeScene(procedure.apparatus, float(procedure.difficulties[level_index]), delay=0.05)
