"""A short demo episode of the blind task, printed as a table; no viewer.

  python -m cassie_suite.demo [--steps 100] [--seed 0]

Drives Cassie with zero PD offsets (the standing pose targets): with no
trained controller the robot sags and falls within about a second, which
the demo reports as it happens (step, reward terms, end reason).
"""
import argparse

import numpy as np

import cassie_suite


def main():
  parser = argparse.ArgumentParser(description=__doc__)
  parser.add_argument("--steps", type=int, default=100)
  parser.add_argument("--seed", type=int, default=0)
  args = parser.parse_args()
  env = cassie_suite.load("blind", command=(0.8, 0.0, 0.0), seed=args.seed)
  ts = env.reset()
  total, totals = 0.0, {}
  for step in range(1, args.steps + 1):
    ts = env.step(np.zeros(env.action_spec().shape))
    total += ts.reward
    for k, v in env.task.reward_terms.items():
      totals[k] = totals.get(k, 0.0) + v
    if step % 10 == 0 or ts.last():
      z = env.task.walker.pelvis_position(env.physics)[2]
      print(f"step {step:4d}  reward {ts.reward:.3f}  pelvis z {z:.3f} m")
    if ts.last():
      break
  print(f"episode: {step} steps, return {total:.2f}, ended by {env.task.end_reason or 'demo limit'}")
  for k, v in totals.items():
    print(f"  {k:22s} {v:7.3f}")


if __name__ == "__main__":
  main()
