"""The walking task's options: one frozen, validated config.

Every option is checked once, here, when the config is built, whether it
comes from `cassie_suite.load(name, **overrides)` or from code that builds
a `Walking` task itself. A new option is one field and one check.
"""
import dataclasses
from typing import Any, Callable, Optional

import numpy as np

from cassie_suite.arenas import base as arena_base
from cassie_suite.tasks import assistance as assistance_lib
from cassie_suite.tasks import commands as commands_lib
from cassie_suite.tasks import curriculum as curriculum_lib
from cassie_suite.tasks import rewards

CONTROL_TIMESTEP = 0.02    # 50 Hz policy
TRAINING_EPISODE_STEPS = 300


def _check_flag(value, name):
  if not isinstance(value, (bool, np.bool_)):
    raise ValueError(f"{name} must be true or false, got {value!r}")
  return bool(value)


def check_max_swing_force(force):
  """`force` if it is None or a positive number of newtons, else ValueError."""
  if force is not None and (isinstance(force, bool) or not isinstance(force, (int, float))
                            or not np.isfinite(force) or force <= 0):
    raise ValueError(f"max_swing_force must be a positive number of newtons or None, got {force!r}")
  return force


def check_velocity_window(seconds):
  """`seconds` if None or a number >= one control step, else ValueError."""
  if seconds is not None and (isinstance(seconds, bool) or not isinstance(seconds, (int, float))
                              or not np.isfinite(seconds) or seconds < CONTROL_TIMESTEP):
    raise ValueError(f"velocity_window must be None or seconds >= {CONTROL_TIMESTEP}, "
                     f"got {seconds!r}")
  return None if seconds is None else float(seconds)


def check_approach(approach):
  """None, or {"distance": [lo, hi], "lateral": [lo, hi]} with lo <= hi,
  distances >= 0.3 m and sideways offsets within 1 m; else ValueError."""
  if approach is None:
    return None
  try:
    spec = {k: tuple(float(v) for v in approach[k]) for k in ("distance", "lateral")}
    unknown = set(approach) - set(spec)
  except (KeyError, TypeError, ValueError):
    spec, unknown = None, set()
  if (spec is None or unknown or any(len(v) != 2 or v[0] > v[1] for v in spec.values())
      or spec["distance"][0] < 0.3 or max(abs(v) for v in spec["lateral"]) > 1.0):
    raise ValueError('approach must be {"distance": [lo, hi], "lateral": [lo, hi]} (m, lo <= hi, '
                     f'distances >= 0.3, |lateral| <= 1), got {approach!r}')
  return spec


def check_end_after_crossing(seconds):
  """`seconds` if None or a number >= 0, else ValueError."""
  if seconds is not None and (isinstance(seconds, bool) or not isinstance(seconds, (int, float))
                              or not np.isfinite(seconds) or seconds < 0):
    raise ValueError(f"end_after_crossing must be None or seconds >= 0, got {seconds!r}")
  return None if seconds is None else float(seconds)


def check_min_reward(min_reward):
  if min_reward is not None and (isinstance(min_reward, bool)
                                 or not isinstance(min_reward, (int, float))
                                 or not 0 <= min_reward < 1):
    raise ValueError(f"min_reward must be a number in [0, 1) or None, got {min_reward!r}")
  return min_reward


def difficulty_sampler(difficulty):
  """A number, a (low, high) uniform range, a callable(random_state), or a
  curriculum's dict (`tasks/curriculum.py`), as a callable(random_state) ->
  difficulty drawn at every reset. A dict gives a new curriculum each call:
  its state belongs to one task."""
  if callable(difficulty):
    return difficulty
  if isinstance(difficulty, dict):
    return curriculum_lib.DifficultyCurriculum.from_spec(difficulty)
  if isinstance(difficulty, (tuple, list)):
    low, high = (arena_base.check_difficulty(d) for d in difficulty)
    if low > high:
      raise ValueError(f"difficulty range must be (low, high) with low <= high, got {difficulty!r}")
    return lambda random_state: random_state.uniform(low, high)
  d = arena_base.check_difficulty(difficulty)
  return lambda random_state: d


@dataclasses.dataclass(frozen=True)
class WalkingOptions:
  """The options of a `Walking` task (defaults: the study's task).

  Attributes:
    command: fixed (vx, vy, turn), or None to draw commands in modes.
    time_limit_steps: control steps before truncation (discount 1).
    difficulty: the arena's difficulty: a number, a (low, high) range, a
      callable(random_state) drawn at every reset, or a per-environment
      curriculum {"start", "step", "jitter", "low", "high"} that moves with
      each episode's outcome (`tasks/curriculum.py`). A training choice.
    visual_actions: if True the action has 12 values: the 10 PD target
      offsets, the clock speed offset and the phase offset.
    height_map: if True the observation ends with the 20 x 30 ground-truth
      height map ahead of the robot (`arenas/height_map.py`), relative to
      the pelvis height.
    start: callable(random_state, arena) -> (x, y, yaw) of the start pose;
      default: the origin, facing +x where the terrain is laid out along +x
      (all but flat ground), else a random heading.
    command_ranges: `CommandRanges` (or its dict) for drawn commands.
    min_reward: if set, a step reward below it ends the episode as a fall
      (the public framework used 0.4); None follows the study's criteria.
    max_swing_force: if set (N), a foot carrying more than this while its
      clock says it is fully in swing ends the episode as a fall
      ("swing_load", after a grace period): a training curriculum that
      rules out standing still on a running clock. None follows the study.
    assistance: None (the study), or a fading virtual torque that holds the
      pelvis upright in training (`tasks/assistance.py`): a strength, or
      {"strength": s, "fade_steps": n}.
    deadbands: None (the framework's reward dead bands), or a
      `rewards.Deadbands` or dict {"velocity": m/s, "orientation":
      quaternion distance}: errors below them cost nothing.
    reward_kernels: None (the framework's weights and scales), or {term:
      {"weight": w, "scale": s}} changing some terms (`rewards.with_kernels`).
    velocity_window: None (the framework: the velocity terms see each
      step's pelvis velocity), or seconds: they see its exponential moving
      average with this time constant. The pelvis sways sideways within
      every step; averaged over about a clock cycle what is left is drift.
    stand_gait: False (the framework: the clock runs the walking gait
      whatever the command), or True: while the command is all zero the
      clock runs the standing gait (both feet in stance), and the gait
      observation says so. Part of the controller's interface.
    observe_velocity: False (the framework), or True: the observation gains
      `walker/heading_frame_velocity` after the robot state, the pelvis
      velocity in the commanded heading's frame, as the real robot's state
      estimator gives it. Part of the controller's interface.
    approach: None (a test apparatus' episodes start at the origin, 3.5 m
      before the near edge), or {"distance": [lo, hi], "lateral": [lo,
      hi]}: a uniform distance (m) before the near edge and a uniform
      sideways offset (m), facing the apparatus. A training choice.
    slow_down_free: False (the study), or True: the forward-velocity term
      costs nothing between 0 and the commanded speed, so slowing down
      before an obstacle is not punished (`rewards.x_velocity`).
    end_after_crossing: None (the study: episodes run to the time limit),
      or seconds: an episode ends this long after the robot has crossed
      the apparatus ("crossed", a truncation: discount 1), so training
      samples are spent on the obstacle, not on flat ground past it.
    privileged_observations: False (the study), or True: the observation
      ends with `privileged` (`tasks/privileged.py`), the obstacle's place,
      kind and difficulty and the robot's heights above the terrain, for an
      asymmetric critic; the actor never reads it. A training choice.
  """
  command: Optional[tuple] = None
  time_limit_steps: int = TRAINING_EPISODE_STEPS
  difficulty: Any = 0.0
  visual_actions: bool = False
  height_map: bool = False
  start: Optional[Callable] = None
  command_ranges: Any = dataclasses.field(default_factory=commands_lib.CommandRanges)
  min_reward: Optional[float] = None
  max_swing_force: Optional[float] = None
  assistance: Any = None
  deadbands: Any = None
  reward_kernels: Any = None
  velocity_window: Optional[float] = None
  stand_gait: bool = False
  observe_velocity: bool = False
  approach: Optional[dict] = None
  slow_down_free: bool = False
  end_after_crossing: Optional[float] = None
  privileged_observations: bool = False

  def __post_init__(self):
    steps = self.time_limit_steps
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps <= 0:
      raise ValueError(f"time limit must be positive, got {steps} steps")
    if self.start is not None and not callable(self.start):
      raise ValueError("start must be a callable(random_state, arena) -> (x, y, yaw)")
    if isinstance(self.command_ranges, dict):
      object.__setattr__(self, "command_ranges",
                         commands_lib.CommandRanges.from_dict(self.command_ranges))
    difficulty_sampler(self.difficulty)
    check_min_reward(self.min_reward)
    check_max_swing_force(self.max_swing_force)
    assistance_lib.Assistance.from_spec(self.assistance)
    rewards.Deadbands.from_dict(self.deadbands)
    rewards.with_kernels(self.reward_kernels)
    object.__setattr__(self, "velocity_window", check_velocity_window(self.velocity_window))
    object.__setattr__(self, "approach", check_approach(self.approach))
    object.__setattr__(self, "end_after_crossing",
                       check_end_after_crossing(self.end_after_crossing))
    for name in ("visual_actions", "height_map", "stand_gait", "observe_velocity",
                 "slow_down_free", "privileged_observations"):
      object.__setattr__(self, name, _check_flag(getattr(self, name), name))

  @classmethod
  def field_names(cls):
    return tuple(f.name for f in dataclasses.fields(cls))
