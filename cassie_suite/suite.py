"""`load(name, **overrides)`: every task of the suite as a dm_env.Environment."""
import numpy as np

from cassie_suite import environment
from cassie_suite.arenas import flat
from cassie_suite.tasks import walking
from cassie_suite.walkers import cassie

ALL_TASKS = ("blind",)

# Overrides every walking task accepts.
_OVERRIDES = ("command", "time_limit", "seed", "random_state", "terrain", "difficulty")


def _arena(terrain):
  if terrain != "flat":
    raise ValueError(f"unknown terrain {terrain!r}; allowed: ['flat']")
  return flat.Flat()


def load(name, **overrides):
  """Builds task `name` as a composer.Environment.

  Overrides: command=(vx, vy, turn) fixes the command; time_limit in seconds
  (default 6 s = 300 control steps); seed (int) or random_state; terrain and
  difficulty choose the arena.
  """
  if name not in ALL_TASKS:
    raise ValueError(f"unknown task {name!r}; allowed: {list(ALL_TASKS)}")
  unknown = sorted(set(overrides) - set(_OVERRIDES))
  if unknown:
    raise ValueError(f"unknown override(s) {unknown} for task {name!r}; allowed: {list(_OVERRIDES)}")
  if "seed" in overrides and "random_state" in overrides:
    raise ValueError("give seed or random_state, not both")
  random_state = overrides.get("random_state", overrides.get("seed"))
  if random_state is not None and not isinstance(random_state, np.random.RandomState):
    if isinstance(random_state, bool) or not isinstance(random_state, (int, np.integer)):
      raise ValueError(f"seed must be an int, got {random_state!r}")
  time_limit = overrides.get("time_limit")
  steps = walking.TRAINING_EPISODE_STEPS
  if time_limit is not None:
    if not np.isfinite(time_limit) or time_limit <= 0:
      raise ValueError(f"time_limit must be a positive number of seconds, got {time_limit!r}")
    steps = int(round(time_limit / walking.CONTROL_TIMESTEP))
  task = walking.Walking(
      walker=cassie.Cassie(), arena=_arena(overrides.get("terrain", "flat")),
      command=overrides.get("command"), time_limit_steps=steps,
      difficulty=overrides.get("difficulty", 0.0))
  return environment.Environment(task, random_state=random_state)
