"""Cost of one height-map observation (20 x 30) on every terrain.

  python benchmarks/height_map_speed.py

Prints microseconds per call (median of repeated batches) per terrain, at
d = 0.5 after one regenerate, for random poses on the terrain, and the
worst case as a share of one control step of `load('blind')` timed in the
same run (budget: 5%).
"""
import timeit

import numpy as np
from dm_control import mjcf

from cassie_suite import arenas
from cassie_suite.arenas import height_map

# A sibling script (this folder is on sys.path when run as a script).
import terrain_step_cost  # pylint: disable=g-bad-import-order


def main():
  rng = np.random.RandomState(0)
  print(f"{'terrain':10s} {'us/call':>8s}")
  worst = 0.0
  for name in arenas.TERRAINS:
    arena = arenas.make(name)
    physics = mjcf.Physics.from_mjcf_model(arena.mjcf_model)
    arena.regenerate(physics, 0.5, np.random.RandomState(1))
    sampler = height_map.HeightMap(arena)
    poses = [(rng.uniform([-1, -1], [8, 1]), rng.uniform(-np.pi, np.pi), 1.0)
             for _ in range(64)]
    def batch():
      for xy, yaw, z in poses:
        sampler(xy, yaw, z)
    batch()
    best = np.median(timeit.repeat(batch, number=20, repeat=7)) / (20 * len(poses))
    worst = max(worst, best)
    print(f"{name:10s} {best * 1e6:8.1f}")
  step = terrain_step_cost.step_seconds("flat")  # one control step, same run
  print(f"worst: {worst * 1e6:.1f} us per observation = {100 * worst / step:.1f}% of a "
        f"{step * 1e3:.2f} ms control step (budget 5%)")


if __name__ == "__main__":
  main()
