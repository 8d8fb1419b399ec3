"""`load(name, **overrides)`: every task of the suite as a dm_env.Environment.

  blind                  flat ground, drawn commands (the blind controller's task)
  visual_<regimen>       the visually guided tasks: the study's regimens
                         (standard, multi, combined, single_{slopes,dropoffs,
                         gaps,bridges}), with the height map and the two
                         clock actions
  visual_multi_relaxed   the multi-test regimen, slowing down not punished
                         (`slow_down_free`; the study's future work)
"""
import numpy as np

from cassie_suite import arenas
from cassie_suite import environment
from cassie_suite import regimen_environment
from cassie_suite import regimens
from cassie_suite.tasks import options as options_lib
from cassie_suite.tasks import walking
from cassie_suite.walkers import cassie

ALL_TASKS = ("blind",) + tuple(regimens.VISUAL_TASKS)

# Overrides handed to `walking.Walking` as they are (defaults: Walking's).
_TASK_OPTIONS = ("min_reward", "start", "max_swing_force", "assistance", "deadbands",
                 "reward_kernels", "velocity_window", "stand_gait", "observe_velocity",
                 "approach", "slow_down_free", "end_after_crossing",
                 "privileged_observations")
_OVERRIDES = ("command", "time_limit", "seed", "random_state", "terrain", "difficulty",
              "command_ranges") + _TASK_OPTIONS
# Task options that change what a controller is told (its observation), not
# only how it is trained: whoever runs a controller runs its task with them.
INTERFACE_OPTIONS = ("stand_gait", "observe_velocity")

# Episodes on a test apparatus: long enough to walk the 3-3.5 m approach,
# cross a 1.5 m obstacle and the 1 m beyond it at 0.8 m/s (about 7.5 s).
APPARATUS_EPISODE_SECONDS = 10.0


def _check_overrides(name, overrides):
  """Checks what `WalkingOptions` does not see: the task's name, the seed,
  the terrain and the time limit in seconds."""
  if name not in ALL_TASKS:
    raise ValueError(f"unknown task {name!r}; allowed: {list(ALL_TASKS)}")
  unknown = sorted(set(overrides) - set(_OVERRIDES))
  if unknown:
    raise ValueError(f"unknown override(s) {unknown} for task {name!r}; allowed: {list(_OVERRIDES)}")
  if "seed" in overrides and "random_state" in overrides:
    raise ValueError("give seed or random_state, not both")
  seed = overrides.get("random_state", overrides.get("seed"))
  if seed is not None and not isinstance(seed, np.random.RandomState):
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
      raise ValueError(f"seed must be an int, got {seed!r}")
  time_limit = overrides.get("time_limit")
  if time_limit is not None and (not np.isfinite(time_limit) or time_limit <= 0):
    raise ValueError(f"time_limit must be a positive number of seconds, got {time_limit!r}")
  if "terrain" in overrides:
    arenas.arena_class(overrides["terrain"])


def _options(terrain, command=None, time_limit=None, difficulty=0.0, visual=False,
             command_ranges=None, **task_options):
  """The task's `WalkingOptions` (which validates every one of them)."""
  if time_limit is None:
    time_limit = (APPARATUS_EPISODE_SECONDS if terrain in arenas.APPARATUS
                  else walking.TRAINING_EPISODE_STEPS * walking.CONTROL_TIMESTEP)
  return options_lib.WalkingOptions(
      command=command, time_limit_steps=int(round(time_limit / walking.CONTROL_TIMESTEP)),
      difficulty=difficulty, visual_actions=visual, height_map=visual,
      command_ranges=command_ranges or {}, **task_options)


def _walking_env(terrain, seed, options):
  task = walking.Walking(walker=cassie.Cassie(), arena=arenas.make(terrain), options=options)
  return environment.Environment(task, random_state=seed)


def load(name, **overrides):
  """Builds task `name`.

  Overrides: command=(vx, vy, turn) fixes the command; time_limit in seconds
  (default 6 s = 300 control steps; 10 s on a test apparatus); seed (int) or
  random_state; terrain (one of `arenas.TERRAINS`) and difficulty (a number
  in [0, 1] or a (low, high) range drawn per episode); min_reward (a step
  reward below it ends the episode as a fall, for training; default off);
  start, a callable(random_state, arena) -> (x, y, yaw) of the start pose;
  command_ranges, a dict for `CommandRanges.from_dict` (drawn commands'
  ranges and mode probabilities: a command curriculum); max_swing_force (N:
  a foot loaded beyond it in full swing ends the episode, for training;
  default off); assistance (a fading virtual hand that carries part of the
  weight and holds the pelvis upright, `tasks/assistance.py`, for
  training; default off); deadbands, a dict {"velocity": m/s,
  "orientation": quaternion distance} of reward dead bands (default the
  framework's 0.05 and 0.005); reward_kernels, {term: {"weight": w,
  "scale": s}} changing some reward terms (`rewards.with_kernels`); velocity_window
  (seconds: the velocity terms see a moving average of the pelvis velocity;
  default off, the framework's per-step velocity); stand_gait (True: a
  zero command switches the clock to the standing gait, both feet in
  stance; default off, the framework's clock always walks); approach
  ({"distance": [lo, hi], "lateral": [lo, hi]}: a test apparatus' episodes
  start a drawn distance before its near edge, for training; default the
  origin, 3.5 m before it); privileged_observations (True: the observation
  ends with the simulator's state for an asymmetric critic,
  `tasks/privileged.py`; default off). `blind` and any task
  given a terrain return a composer.Environment; a visual regimen without a
  terrain returns a `RegimenEnvironment` drawing each episode's terrain.
  """
  _check_overrides(name, overrides)
  seed = overrides.get("random_state", overrides.get("seed"))
  visual = name != "blind"
  if name in regimens.RELAXED_TASKS:
    overrides = dict(overrides, slow_down_free=overrides.get("slow_down_free", True))
  kwargs = dict(command=overrides.get("command"), time_limit=overrides.get("time_limit"),
                visual=visual, command_ranges=overrides.get("command_ranges"),
                **{k: overrides[k] for k in _TASK_OPTIONS if k in overrides})
  if not visual or "terrain" in overrides:
    default_difficulty = 0.0 if not visual else regimens.DIFFICULTY_RANGE
    terrain = overrides.get("terrain", "flat")
    if visual and kwargs["command"] is None:
      kwargs["command"] = regimens.REGIMENS[regimens.VISUAL_TASKS[name]].command_for(terrain)
    options = _options(terrain, difficulty=overrides.get("difficulty", default_difficulty),
                       **kwargs)
    return _walking_env(terrain, seed, options)
  regimen = regimens.REGIMENS[regimens.VISUAL_TASKS[name]]
  if isinstance(seed, np.random.RandomState):
    seed = int(seed.randint(2**31))
  difficulty = overrides.get("difficulty", regimens.DIFFICULTY_RANGE)
  # Every option checked now, not at the first episode of each terrain.
  checked = {terrain: _options(terrain, **dict(kwargs, difficulty=difficulty, command=(
      kwargs["command"] if kwargs["command"] is not None else regimen.command_for(terrain))))
             for terrain in regimen.terrains}

  def make(terrain, terrain_seed):
    return _walking_env(terrain, terrain_seed, checked[terrain])
  return regimen_environment.RegimenEnvironment(regimen, make, seed=seed)
