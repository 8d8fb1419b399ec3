"""Control-step cost of `load('blind')` on every terrain, relative to flat.

  python benchmarks/terrain_step_cost.py

Terrain geoms add collision work at every one of the 40 physics sub-steps
(the world body's box hierarchy, the height field's prisms). Zero action,
fixed zero command, d = 0.5; best of 5 batches of 25 steps, resetting on
episode end (a fall), so the figures mix standing and falling.
"""
import timeit

import numpy as np

import cassie_suite
from cassie_suite import arenas


def step_seconds(terrain):
  env = cassie_suite.load("blind", terrain=terrain, difficulty=0.5, command=(0.0, 0.0, 0.0),
                          seed=0)
  env.reset()
  action = np.zeros(env.action_spec().shape)
  def steps():
    for _ in range(25):
      if env.step(action).last():
        env.reset()
  steps()
  return min(timeit.repeat(steps, number=1, repeat=5)) / 25


def main():
  flat = step_seconds("flat")
  print(f"{'terrain':10s} {'ms/step':>8s} {'vs flat':>8s}")
  for name in arenas.TERRAINS:
    t = flat if name == "flat" else step_seconds(name)
    print(f"{name:10s} {t * 1e3:8.3f} {t / flat:8.2f}")


if __name__ == "__main__":
  main()
