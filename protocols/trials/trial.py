"""One trial, viewer-free: a controller walks one scene until the outcome is decided.

A scene is the environment side of a trial, injected so that the trial does
not care whether it is cassie_suite's world (WorldScene) or a stand-in
(protocols.trials.fake_world). A scene has:
  apparatus: a geometry.Apparatus of the current difficulty;
  control_timestep: s per control step;
  begin(spec) -> dm_env.TimeStep: seeds and resets for TrialSpec `spec`,
    the robot standing spec.start_distance before the near edge and
    spec.lateral_offset to the side of the centre line, facing +x;
  step(action) -> dm_env.TimeStep;
  sample() -> Sample: what the measures and the judge need, now.
A scene factory, make_scene(procedure, level_index, task_name[, task_options])
-> scene (the options only when the controller has some: its interface), is
called once per difficulty level (one MJCF compile per level), unless the
scene says `serves_every_level`: it then takes each trial's difficulty from
the spec at `begin`, and one compile serves every level of the procedure.

A controller has reset() and act(timestep) -> action (agents.load_controller
returns one; protocols.trials.controllers has scripted ones).
"""
import dataclasses
import math
import time
from typing import Tuple

import numpy as np

from cassie_suite.tasks import termination
from protocols.trials import geometry
from protocols.trials import footfalls as footfalls_lib
from protocols.trials import measures, outcomes, procedures


def control_time(steps, control_timestep):
  """The time (s) after `steps` control steps: a multiple of the timestep,
  rounded to 1 ns so that 298 x 0.02 reads 5.96, not a float sum's
  5.959999999999416."""
  return round(int(steps) * float(control_timestep), 9)


@dataclasses.dataclass(frozen=True)
class Sample:
  """The robot after one control step (world frame, SI units).

  `time` is `control_time(steps taken, control timestep)`.
  """
  time: float
  pelvis: np.ndarray  # (3,)
  pelvis_up_z: float
  support_height: float  # support surface directly beneath the pelvis
  foot_force: np.ndarray  # (2,) contact-force magnitude, left and right (N)
  foot_position: np.ndarray  # (2, 3) foot centres
  toe_x: np.ndarray  # (2,) x of each toe
  body_contact: str = ""  # an upper-body geom on the terrain: a fall
  stumble_contact: str = ""  # a lower-leg geom on the terrain: a stumble


@dataclasses.dataclass(frozen=True)
class TrialResult:
  spec: procedures.TrialSpec
  controller: str
  apparatus: geometry.Apparatus
  ending: outcomes.Ending
  measures: dict
  footfalls: Tuple[footfalls_lib.Footfall, ...]
  control_steps: int
  wall_time: float
  stumbles: "Stumbles" = None


@dataclasses.dataclass(frozen=True)
class Stumbles:
  """Lower-leg contacts with the terrain in a trial, coded as trips.

  Attributes:
    count: contact onsets (a control step with a lower-leg contact after
      one without).
    first_time: s of the first onset, NaN if none.
    first_part: the geom of the first onset, '' if none.
  """
  count: int = 0
  first_time: float = math.nan
  first_part: str = ""


def count_stumbles(samples):
  """The Stumbles of a trial's samples (see `Stumbles`)."""
  count, first_time, first_part, touching = 0, math.nan, "", False
  for sample in samples:
    now = bool(sample.stumble_contact)
    if now and not touching:
      if count == 0:
        first_time, first_part = sample.time, sample.stumble_contact
      count += 1
    touching = now
  return Stumbles(count, first_time, first_part)


def run_trial(scene, controller, spec, procedure, controller_name=""):
  """Runs one trial to its end and measures it.

  The trial stops at the first control step whose state decides the outcome
  (outcomes.judge), or when the environment ends the episode itself.
  """
  started = time.perf_counter()
  timestep = scene.begin(spec)
  controller.reset()
  samples = [scene.sample()]
  ending = None
  # The judge ends a trial at the time limit; the bound is a safety net.
  max_steps = int(math.ceil(spec.time_limit / scene.control_timestep)) + 10
  window = procedure.criteria.still_steps(scene.control_timestep)
  for _ in range(max_steps):
    timestep = scene.step(controller.act(timestep))
    samples.append(scene.sample())
    state = _state(samples, window)
    ending = outcomes.judge(state, scene.apparatus, procedure.criteria, spec.time_limit)
    if ending is None and timestep.last():
      ending = outcomes.task_ending(state, scene.apparatus, timestep.discount)
    if ending is not None:
      break
  if ending is None:
    raise RuntimeError(f"trial {spec.key} ran {max_steps} steps past its time limit")
  return _measure(samples, ending, scene.apparatus, spec, procedure, controller_name, started)


def _state(samples, window):
  """The judge's State after the last of `samples`; its advance is the
  pelvis's forward travel over the last `window` control steps (the
  stand-still rule's window), inf until the trial has run that long."""
  sample = samples[-1]
  advance = math.inf
  if len(samples) > window:
    advance = float(sample.pelvis[0] - samples[-1 - window].pelvis[0])
  return outcomes.State(sample.time, tuple(sample.pelvis), sample.pelvis_up_z,
                        sample.support_height, sample.body_contact, advance)


def _measure(samples, ending, apparatus, spec, procedure, controller_name, started):
  times = np.array([s.time for s in samples])
  pelvis = np.array([s.pelvis for s in samples])
  events = footfalls_lib.detect(
      times, np.array([s.foot_force for s in samples]),
      np.array([s.foot_position for s in samples]), np.array([s.toe_x for s in samples]),
      apparatus, procedure.thresholds,
      pelvis_reached_edge=bool(pelvis[:, 0].max() >= apparatus.near_edge_x))
  values = measures.trial_measures(measures.Trajectory(times, pelvis), events, apparatus)
  return TrialResult(spec, controller_name, apparatus, ending, values, tuple(events),
                     len(samples) - 1, time.perf_counter() - started,
                     count_stumbles(samples))


# --- cassie_suite's world. -----------------------------------------------------

class WorldScene:
  """A cassie_suite environment on a test apparatus, as a scene.

  Needs from the world: cassie_suite.load(task, terrain=, difficulty=,
  command=, time_limit=, start=callable(random_state, arena) -> (x, y, yaw)),
  env.task.arena (an apparatus arena: geometry, height_at) and
  env.task.walker with pelvis_position, pelvis_quaternion,
  toe_heel_positions, the observables foot_positions and foot_contact_forces
  (2 x 3 values each); env.task.step_count, body_contact(physics) and
  stumble_contact(physics).
  """

  # The world's arenas are compiled at difficulty 0 and every reset moves the
  # terrain to its episode's difficulty in place, so one compiled scene gives
  # every level bit for bit what a scene compiled for it would (tested).
  serves_every_level = True

  def __init__(self, make_env, difficulty=0.0):
    """make_env(start, difficulty) builds the environment, `start` being its
    start-pose callable and `difficulty` its per-episode difficulty callable;
    `difficulty` is the level of the compiling reset."""
    self._spec = None
    self._first_difficulty = float(difficulty)
    self._env = make_env(self._start_pose, self._episode_difficulty)
    self._task = self._env.task
    self._walker = self._task.walker
    # A first reset compiles the model, so that every trial's reset, in a run
    # or replayed alone, starts from the same compiled, reset environment.
    self._env.reset()
    self.control_timestep = float(self._env.control_timestep())
    self.apparatus = geometry.from_arena(self._task.arena)
    # The walker's declared observables, bound once: the model is compiled
    # once per scene, so the physics they read stays the same.
    observables = self._walker.observables
    self._foot_forces = observables.foot_contact_forces.observation_callable(self._env.physics)
    self._foot_positions = observables.foot_positions.observation_callable(self._env.physics)

  @property
  def env(self):
    return self._env

  def _episode_difficulty(self, random_state):
    del random_state
    return self._first_difficulty if self._spec is None else self._spec.difficulty

  def _start_pose(self, random_state, arena):
    del random_state
    if self._spec is None:  # the compiling reset: any valid pose will do
      return 0.0, 0.0, 0.0
    layout = geometry.from_arena(arena)
    return (layout.near_edge_x - self._spec.start_distance,
            layout.centre_y + self._spec.lateral_offset, 0.0)

  def begin(self, spec):
    self._spec = spec
    self._env.random_state.seed(spec.seed)
    timestep = self._env.reset()
    self.apparatus = geometry.from_arena(self._task.arena)
    return timestep

  def step(self, action):
    return self._env.step(action)

  def sample(self):
    physics, walker = self._env.physics, self._walker
    pelvis = walker.pelvis_position(physics)
    return Sample(
        time=control_time(self._task.step_count, self.control_timestep), pelvis=pelvis,
        pelvis_up_z=termination.up_z(walker.pelvis_quaternion(physics)),
        support_height=float(self._task.arena.height_at(pelvis[:2])),
        foot_force=np.linalg.norm(np.reshape(self._foot_forces(), (2, 3)), axis=1),
        foot_position=np.reshape(self._foot_positions(), (2, 3)).copy(),
        toe_x=walker.toe_heel_positions(physics)[:, 0, 0],
        body_contact=self._task.body_contact(physics),
        stumble_contact=self._task.stumble_contact(physics))


def make_world_scene(procedure, level_index, task_name="blind", task_options=None):
  """The world's scene for one level of `procedure` (one MJCF compile);
  `task_options` are the controller's interface options (cassie_suite.load's)."""
  import cassie_suite  # pylint: disable=import-outside-toplevel

  difficulty = float(procedure.difficulties[level_index])
  # The protocols' judge ends the trial at its own time limit; the task's own
  # limit is a little later so that it never ends first.
  time_limit = procedure.time_limit + 1.0

  def make_env(start, episode_difficulty):
    return cassie_suite.load(task_name, terrain=procedure.apparatus,
                             difficulty=episode_difficulty,
                             command=tuple(procedure.command), time_limit=time_limit,
                             start=start, **(task_options or {}))

  return WorldScene(make_env, difficulty)
