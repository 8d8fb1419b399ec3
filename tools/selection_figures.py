"""Quick walking figures of checkpoints, on selection seeds, to pick one to ship.

  python tools/selection_figures.py runs/stage24_snaps/655360 runs/stage24_snaps/1081344
  python tools/selection_figures.py --straight 10 --seed 2000 DIR...

Prints one JSON line per controller directory: at 0.8 m/s straight ahead
(`--straight` episodes of 20 s) the fall rate, forward and lateral speed and
the largest lateral drift; at 0.8 m/s turning +-0.3 rad/s (`--turns`
episodes of 10 s each) the fall rate, mean seconds up and turn rate.
Seeds start at `--seed` (default 1000), apart from `agents.evaluate`'s 0-99,
so that choosing among checkpoints does not fit the figures later reported.
The session-4 and session-5 selection figures of docs/training_log.md are these (4
straight and 2 turn episodes per checkpoint, seeds 1000+, then 10 straight
from 2000 for the final choice).
"""
import argparse
import json

import agents
from agents import evaluate

STRAIGHT_SECONDS, TURN_SECONDS = 20.0, 10.0
TURN_RATE = 0.3  # rad/s, inside the standard range


def selection_figures(controller, straight=4, turns=2, seed=1000):
  """The figures of one controller (an object with reset() and act())."""
  s = evaluate.summarise([
      evaluate.run_episode(controller, evaluate.TEST_COMMAND, STRAIGHT_SECONDS, seed + i)
      for i in range(straight)])
  figures = {"straight": {"fall_rate": s["fall_rate"], "forward_speed": round(s["forward_speed"], 3),
                          "lateral_speed": round(s["lateral_speed"], 3),
                          "max_lateral_drift": round(s["max_lateral_drift"], 2)}}
  for turn in (TURN_RATE, -TURN_RATE):
    command = (evaluate.TEST_COMMAND[0], 0.0, turn)
    t = evaluate.summarise([evaluate.run_episode(controller, command, TURN_SECONDS, seed + 100 + i)
                            for i in range(turns)])
    figures[f"turn {turn:+.1f}"] = {"fall_rate": t["fall_rate"],
                                    "mean_seconds": round(t["mean_seconds"], 1),
                                    "turn_rate": round(t["turn_rate"], 3)}
  return figures


def main(argv=None):
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("controllers", nargs="+", help="controller or run directories")
  parser.add_argument("--straight", type=int, default=4, help="20 s episodes at 0.8 m/s")
  parser.add_argument("--turns", type=int, default=2, help="10 s episodes per turn direction")
  parser.add_argument("--seed", type=int, default=1000, help="first seed (evaluation uses 0-99)")
  args = parser.parse_args(argv)
  if args.straight < 1 or args.turns < 1:
    parser.error("--straight and --turns must be at least 1")
  for path in args.controllers:
    figures = selection_figures(agents.load_controller(path), args.straight, args.turns, args.seed)
    print(json.dumps(dict(controller=path, **figures)), flush=True)


if __name__ == "__main__":
  main()
