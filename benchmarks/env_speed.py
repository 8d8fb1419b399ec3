"""Control steps per second of load('blind') against bare MuJoCo, same run.

The bare bound steps the same compiled model with one mj_step(model, data,
40) per control step and the same PD targets, resetting at the same steps
as the environment's episodes. The ratio env / bare is the share of time
the environment leaves to physics (goal >= 0.85).

  python benchmarks/env_speed.py [--steps 3000]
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
  ts = env.reset()
  resets = []
  start = time.perf_counter()
  for i, a in enumerate(acts):
    ts = env.step(a)
    if ts.last():
      resets.append(i)
      env.reset()
  return len(acts) / (time.perf_counter() - start), resets


def time_bare(env, acts, resets):
  """Steps per second of bare mj_step on env's model, resetting where env did."""
  env.reset()
  physics = env.physics
  model, data = physics.model.ptr, physics.data.ptr
  initial = (physics.data.qpos.copy(), physics.data.qvel.copy())
  reset_at = set(resets)
  offset = env.task.walker.indices["actuators"]
  start = time.perf_counter()
  for i, a in enumerate(acts):
    data.ctrl[offset] = a + STANDING_OFFSET
    mujoco.mj_step(model, data, 40)
    if i in reset_at:
      data.qpos[:], data.qvel[:] = initial
      data.time = 0.0
      mujoco.mj_forward(model, data)
  return len(acts) / (time.perf_counter() - start)


def bare_bound(steps=2000):
  """Bare-MuJoCo control steps per second on one core (for other benchmarks)."""
  env = cassie_suite.load("blind")
  acts = actions(steps)
  _, resets = time_env(env, acts[:200])
  return time_bare(env, acts, resets)


def main():
  parser = argparse.ArgumentParser(description=__doc__)
  parser.add_argument("--steps", type=int, default=3000)
  args = parser.parse_args()
  env = cassie_suite.load("blind", seed=0)
  acts = actions(args.steps)
  time_env(env, acts[:100])  # warm up
  env_sps, resets = time_env(env, acts)
  bare_sps = time_bare(env, acts, resets)
  print(f"env  {env_sps:8.1f} control steps/s ({len(resets)} resets)")
  print(f"bare {bare_sps:8.1f} control steps/s (mj_step x 40, same model, same resets)")
  print(f"ratio env/bare = {env_sps / bare_sps:.3f}")


if __name__ == "__main__":
  main()
