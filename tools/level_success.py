"""Success of controllers on chosen levels of a procedure: a quick comparison.

  python tools/level_success.py slopes controllers/framework_blind runs/v_slopes_b \
      [--size study] [--levels 8:12] [--trials 10]

Runs the protocol's own trials (the same seeds `protocols.run` gives them at
this size, so they are held out from training) on levels [a, b) of the
procedure, trials 0..N-1, and prints the crossings per level and pooled with
a 95% Wilson interval. Nothing is written: for choosing between training
choices and checkpoints; the study's results come from `protocols.run`.
"""
import argparse
import os
import sys

os.environ.setdefault("MUJOCO_GL", "disable")


def main(argv=None):
  parser = argparse.ArgumentParser(prog="python tools/level_success.py",
                                   description=__doc__.splitlines()[0])
  parser.add_argument("procedure")
  parser.add_argument("controllers", nargs="+", help="controller directories, checkpoints, "
                      "run directories or python:module:factory")
  parser.add_argument("--size", default="study")
  parser.add_argument("--levels", default="8:12", help="a:b, level indices a..b-1")
  parser.add_argument("--trials", type=int, default=10)
  args = parser.parse_args(argv)
  # pylint: disable=import-outside-toplevel
  import agents
  from protocols.trials import controllers as controllers_lib, measures, procedures, trial
  procedure = procedures.get(args.procedure, args.size)
  first, _, last = args.levels.partition(":")
  levels = range(int(first), int(last))
  if not levels or levels[-1] >= procedure.num_levels or args.trials > procedure.trials_per_level:
    parser.error(f"levels {args.levels} / {args.trials} trials do not fit the {args.size} size "
                 f"({procedure.num_levels} levels x {procedure.trials_per_level} trials)")
  for source in args.controllers:
    controller = agents.load_controller(source)
    task = controllers_lib.task_name(controller)
    options = controllers_lib.task_options(controller)
    pooled = []
    for level in levels:
      scene = trial.make_world_scene(procedure, level, task, options)
      outcomes = [trial.run_trial(scene, controller, procedure.trial(level, t), procedure,
                                  source).ending.outcome for t in range(args.trials)]
      pooled += outcomes
      rate = measures.success_rate(outcomes)
      print(f"{source:40s} level {level:3d} d={procedure.difficulties[level]:.3f} "
            f"{scene.apparatus.natural_value:7.2f} {scene.apparatus.natural_unit}: "
            f"{rate.successes}/{rate.trials}", flush=True)
    rate = measures.success_rate(pooled)
    print(f"{source:40s} pooled: {rate.successes}/{rate.trials} = {100 * rate.rate:.0f}% "
          f"[{100 * rate.lo:.0f}, {100 * rate.hi:.0f}]", flush=True)
  return 0


if __name__ == "__main__":
  sys.exit(main())
