"""Control steps per second of load('blind') against bare MuJoCo, same run.

The bare bound replays exactly the environment's episodes on the same
compiled model: the same initial states, the same PD targets, one
mj_step(model, data, 40) per control step and an mj_forward per reset, so
both sides do the same physics and the ratio env / bare is the share of
the time the environment leaves to it (goal >= 0.85). Each side is timed
`--repeats` times, alternating, and the best of each is kept.

  python benchmarks/env_speed.py [--steps 3000] [--repeats 3]
"""
import argparse
import time

import mujoco
import numpy as np

import cassie_suite
from cassie_suite.walkers.cassie import STANDING_OFFSET


def actions(n, seed=0):
  # Small random PD offsets: the robot totters and falls, so resets are timed too.
  return np.random.RandomState(seed).normal(0.0, 0.1, size=(n, 10))


def time_env(env, acts):
  """Steps the environment; returns steps/s and its episodes' (start, initial state)."""
  env.reset()
  physics = env.physics
  episodes = [(0, physics.data.qpos.copy(), physics.data.qvel.copy())]
  start = time.perf_counter()
  for i, a in enumerate(acts):
    if env.step(a).last():
      env.reset()
      episodes.append((i + 1, physics.data.qpos.copy(), physics.data.qvel.copy()))
  return len(acts) / (time.perf_counter() - start), episodes


def time_bare(env, acts, episodes):
  """Steps per second of bare mj_step replaying `episodes` on env's model."""
  physics = env.physics
  model, data = physics.model.ptr, physics.data.ptr
  actuators = env.task.walker.indices["actuators"]
  starts = {s: (q, v) for s, q, v in episodes}
  start = time.perf_counter()
  for i, a in enumerate(acts):
    if i in starts:
      data.qpos[:], data.qvel[:] = starts[i]
      mujoco.mj_forward(model, data)
    data.ctrl[actuators] = a + STANDING_OFFSET
    mujoco.mj_step(model, data, 40)
  return len(acts) / (time.perf_counter() - start)


def measure(steps=3000, repeats=3, seed=0):
  env = cassie_suite.load("blind", seed=seed)
  acts = actions(steps)
  time_env(env, acts[:100])  # warm up
  env_best, bare_best, n_episodes = 0.0, 0.0, 0
  for _ in range(repeats):
    env_sps, episodes = time_env(env, acts)
    env_best = max(env_best, env_sps)
    bare_best = max(bare_best, time_bare(env, acts, episodes))
    n_episodes = len(episodes)
  return env_best, bare_best, n_episodes


def bare_bound(steps=1000):
  """Bare-MuJoCo control steps per second on one core (for other benchmarks)."""
  return measure(steps, repeats=1)[1]


def main():
  parser = argparse.ArgumentParser(description=__doc__)
  parser.add_argument("--steps", type=int, default=3000)
  parser.add_argument("--repeats", type=int, default=3)
  args = parser.parse_args()
  env_sps, bare_sps, n = measure(args.steps, args.repeats)
  print(f"env  {env_sps:8.1f} control steps/s ({n} episodes)")
  print(f"bare {bare_sps:8.1f} control steps/s (mj_step x 40, same model, same episodes)")
  print(f"ratio env/bare = {env_sps / bare_sps:.3f}")


if __name__ == "__main__":
  main()
