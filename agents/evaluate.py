"""Walking figures of a controller on flat ground; `python -m agents.evaluate DIR`.

  python -m agents.evaluate controllers/blind [--episodes 100] [--seconds 20]

Runs the deterministic policy (a) at the study's test command, 0.8 m/s
straight ahead, for `--episodes` seeds of `--seconds` each, and (b) over
bins of the standard command range, straight at 0.4 and 1.2 m/s, and on a
zero command. Prints a table
and writes DIR/evaluation.json.

Figures per episode (defined here once; summaries average them and give
the fall rate and the mean episode duration in seconds):
  fell: the episode ended by a fall before the time limit.
  forward_speed: mean pelvis velocity along the commanded heading (m/s).
  lateral_speed: mean pelvis velocity across it (m/s).
  turn_rate: mean pelvis yaw rate (rad/s), from the unwrapped yaw.
  lateral_drift: largest distance of the pelvis from the line through the
    start along the commanded heading (m); only for zero turn commands.
  touchdowns_per_cycle: touchdowns of each foot per clock cycle, averaged
    over both feet (a walk at the clock's cadence gives about 1).
  end_reason: how the episode ended (the task's `end_reason`: time_limit,
    pelvis_low, body_contact, ...); summaries count them in `end_reasons`.
"""
import argparse
import collections
import json
import os
import sys
import time

import numpy as np

import cassie_suite
from cassie_suite.tasks import clock as clock_lib
from cassie_suite.walkers import cassie as cassie_lib

TEST_COMMAND = (0.8, 0.0, 0.0)
# Touchdown hysteresis on the net foot contact force (N): the protocols'
# footfall thresholds (about 15% and 6% of body weight).
TOUCHDOWN_N, LIFTOFF_N = 50.0, 20.0
FORWARD_BINS = ((-0.5, 0.0), (0.0, 0.5), (0.5, 1.0), (1.0, 1.5))
# Straight commands at other speeds: does it follow a speed command?
STRAIGHT_SPEEDS = (0.4, 1.2)


def run_episode(controller, command, seconds, seed):
  """Runs one deterministic episode; returns its walking figures."""
  env = cassie_suite.load("blind", command=command, time_limit=seconds, seed=seed,
                          **getattr(controller, "task_options", {}))
  ts = env.reset()
  controller.reset()
  task, walker = env.task, env.task.walker
  start = walker.pelvis_position(env.physics)[:2]
  heading0 = task.heading
  in_contact = np.ones(2, dtype=bool)  # the standing pose has both feet down
  touchdowns = np.zeros(2, dtype=int)
  velocities, lateral, yaws = [], [], [walker.pelvis_yaw(env.physics)]
  steps = 0
  while not ts.last():
    ts = env.step(controller.act(ts))
    steps += 1
    physics = env.physics
    h = task.heading
    v = walker.pelvis_linear_velocity(physics)
    velocities.append((np.cos(h) * v[0] + np.sin(h) * v[1], -np.sin(h) * v[0] + np.cos(h) * v[1]))
    d = walker.pelvis_position(physics)[:2] - start
    lateral.append(-np.sin(heading0) * d[0] + np.cos(heading0) * d[1])
    yaws.append(walker.pelvis_yaw(physics))
    force = np.linalg.norm(cassie_lib.unpack_sensors(walker.sensor_block(physics))["foot_force"], axis=1)
    landed = ~in_contact & (force > TOUCHDOWN_N)
    touchdowns += landed
    in_contact = np.where(in_contact, force > LIFTOFF_N, force > TOUCHDOWN_N)
  velocities = np.array(velocities)
  seconds_run = steps * 0.02
  cycles = seconds_run / clock_lib.NOMINAL_CYCLE_TIME
  return {
      "seed": seed, "command": list(command), "steps": steps,
      "fell": task.end_reason not in ("time_limit", "crossed", None),
      "end_reason": task.end_reason,
      "forward_speed": float(velocities[:, 0].mean()),
      "lateral_speed": float(velocities[:, 1].mean()),
      "turn_rate": float((np.unwrap(yaws)[-1] - yaws[0]) / seconds_run),
      "lateral_drift": float(np.abs(lateral).max()) if command[2] == 0 else None,
      "touchdowns_per_cycle": float(touchdowns.mean() / cycles) if cycles > 0 else 0.0,
  }


def summarise(episodes):
  fell = np.array([e["fell"] for e in episodes])
  def mean(key):
    vals = [e[key] for e in episodes if e[key] is not None]
    return float(np.mean(vals)) if vals else None
  command = np.array([e["command"] for e in episodes])
  def error(key, column):
    return float(np.mean(np.abs(np.array([e[key] for e in episodes]) - command[:, column])))
  drifts = [e["lateral_drift"] for e in episodes if e["lateral_drift"] is not None]
  return {
      "episodes": len(episodes), "fall_rate": float(fell.mean()),
      "mean_seconds": float(np.mean([e["steps"] for e in episodes])) * 0.02,
      "survival_rate": float(1 - fell.mean()),
      "forward_speed": mean("forward_speed"),
      "forward_speed_error": error("forward_speed", 0),
      "lateral_speed": mean("lateral_speed"),
      "lateral_speed_error": error("lateral_speed", 1),
      "turn_rate": mean("turn_rate"),
      "turn_rate_error": error("turn_rate", 2),
      "max_lateral_drift": float(np.max(drifts)) if drifts else None,
      "touchdowns_per_cycle": mean("touchdowns_per_cycle"),
      "end_reasons": dict(sorted(collections.Counter(
          str(e.get("end_reason")) for e in episodes).items())),
  }


def evaluate(controller, episodes=100, seconds=20.0, bin_episodes=5, bin_seconds=10.0, seed=0,
             log=print):
  """All walking figures of `controller` (an object with reset() and act(ts))."""
  rng = np.random.RandomState(seed)
  t0 = time.time()
  test = [run_episode(controller, TEST_COMMAND, seconds, seed + i) for i in range(episodes)]
  log(f"test command: {episodes} episodes in {time.time() - t0:.0f} s")
  bins = {}
  for low, high in FORWARD_BINS:
    eps = []
    for i in range(bin_episodes):
      command = (rng.uniform(low, high), rng.uniform(-0.3, 0.3), rng.uniform(-0.4, 0.4))
      eps.append(run_episode(controller, command, bin_seconds, seed + 10_000 + len(bins) * 100 + i))
    bins[f"forward {low:+.1f}..{high:+.1f}"] = summarise(eps)
  for k, speed in enumerate(STRAIGHT_SPEEDS):
    bins[f"straight {speed:.1f} m/s"] = summarise([
        run_episode(controller, (speed, 0.0, 0.0), bin_seconds, seed + 30_000 + 100 * k + i)
        for i in range(bin_episodes)])
  stand = [run_episode(controller, (0.0, 0.0, 0.0), bin_seconds, seed + 20_000 + i)
           for i in range(bin_episodes)]
  bins["zero command"] = summarise(stand)
  return {"test_command": {"command": list(TEST_COMMAND), "seconds": seconds,
                           **summarise(test)},
          "command_bins": bins, "seed": seed}


def format_table(result):
  rows = [("test 0.8 m/s", result["test_command"])] + list(result["command_bins"].items())
  out = [f"{'condition':24s} {'n':>4s} {'falls':>6s} {'secs':>6s} {'v_fwd':>7s} {'|err|':>6s} {'v_lat':>7s} "
         f"{'|err|':>6s} {'turn':>6s} {'|err|':>6s} {'drift':>6s} {'td/cyc':>6s}  ends"]
  for name, s in rows:
    drift = "" if s["max_lateral_drift"] is None else f"{s['max_lateral_drift']:.2f}"
    out.append(f"{name:24s} {s['episodes']:4d} {s['fall_rate']:6.2f} {s['mean_seconds']:6.1f} "
               f"{s['forward_speed']:7.3f} "
               f"{s['forward_speed_error']:6.3f} {s['lateral_speed']:7.3f} "
               f"{s['lateral_speed_error']:6.3f} {s['turn_rate']:6.3f} {s['turn_rate_error']:6.3f} "
               f"{drift:>6s} "
               f"{s['touchdowns_per_cycle']:6.2f}  "
               + " ".join(f"{k}:{v}" for k, v in s.get("end_reasons", {}).items()))
  return "\n".join(out)


def main(argv=None):
  parser = argparse.ArgumentParser(prog="python -m agents.evaluate", description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument("controller", help="a controller directory (e.g. controllers/blind), "
                      "or python:package.module:factory for an outside controller")
  parser.add_argument("--out", default=None,
                      help="where evaluation.json goes (default: the controller directory; "
                           "needed for an outside controller)")
  parser.add_argument("--episodes", type=int, default=100)
  parser.add_argument("--seconds", type=float, default=20.0)
  parser.add_argument("--bin-episodes", type=int, default=5)
  parser.add_argument("--seed", type=int, default=0)
  args = parser.parse_args(argv)
  outside = args.controller.startswith("python:")
  if not outside and not os.path.isdir(args.controller):
    parser.error(f"no controller directory at {args.controller!r}")
  if outside and args.out is None:
    parser.error("an outside controller has no directory: say where evaluation.json goes "
                 "with --out DIR")
  # The checkpoint loader; imported here so the module stays light.
  import agents  # pylint: disable=g-import-not-at-top
  from agents.controllers import checkpoint, composition  # pylint: disable=g-import-not-at-top
  try:
    controller = agents.load_controller(args.controller)
  except (checkpoint.CheckpointError, ValueError) as error:
    parser.error(str(error))
  result = evaluate(controller, args.episodes, args.seconds, args.bin_episodes, seed=args.seed,
                    log=lambda m: print(m, file=sys.stderr))
  print(format_table(result))
  # Which controller these figures are of: its composition and checksum.
  result["controller"] = args.controller
  if not outside:
    result["controller_sha256"] = composition.checksum(args.controller)
  describe = getattr(controller, "describe", None)
  if callable(describe):
    result["composition"] = describe()
  out = args.out or args.controller
  os.makedirs(out, exist_ok=True)
  path = os.path.join(out, "evaluation.json")
  tmp = path + ".tmp"
  with open(tmp, "w") as f:
    json.dump(result, f, indent=1)
  os.replace(tmp, path)
  print(f"wrote {path}")


if __name__ == "__main__":
  main()
