"""`python -m protocols.run slopes|dropoffs|gaps|bridges|all`: run the study's trials.

  python -m protocols.run slopes [--controllers all|controllers/blind,...]
      [--size quick|study|full] [--levels N --trials M] [--workers K] [--out results/]
      [--seed N] [--executor local|ray [--address auto|HOST:PORT]]

With no --controllers it tests the blind base against the controllers
trained on the obstacles being run, from the shipped controllers: on one
obstacle framework_blind and its single-test controller
(visual_single_<obstacle>); with `all` as the procedure the four
single-test ones and visual_multi (trained on all four) as well.
`--controllers all` tests every shipped controller. `--seed N` (N >= 1)
is a replication: every trial gets a fresh seed derived from N
(protocols.procedures); the default, 0, is the study's seeds. A results
directory holds one seed (manifest.json records it) and refuses another.

Trials run in parallel over K workers (default: all cores), grouped by
difficulty level; a worker compiles one model per controller interface and
moves the terrain to each trial's level at its reset: local
processes, or with `--executor ray` Ray actors on this machine or a cluster
(protocols/trials/executor.py; docs/cluster.md). The
run is resumable: trials.csv and footfalls.csv are append-only, each trial's
rows synced to disk as it completes (protocols.tables); a rerun after any
interruption, kill -9 included, repairs the files and runs only the trials
that are missing. At the end it prints a summary per controller and
difficulty band and draws the figure (protocols.figure).
"""
import argparse
import dataclasses
import importlib
import os
import sys

from protocols.trials import controllers as controllers_lib
from protocols.trials import procedures, sweep

DEFAULT_BACKEND = sweep.DEFAULT_BACKEND


# --- Which controllers. ------------------------------------------------------------

# The default comparison: the blind base against the controllers trained on
# the obstacles being run. visual_multi joins only a run of all four (its
# regimen): on one obstacle it would add half again to the main job's time,
# which a first look keeps under two minutes.
BASE_CONTROLLER = "framework_blind"
SINGLE_TEST = "visual_single_{}"
MULTI_TEST = "visual_multi"
ALL = "all"  # --controllers all: every shipped controller


def comparison(procedure_names):
  """The shipped controllers' names a run of `procedure_names` tests by
  default: the blind base and each obstacle's single-test controller, and
  the multi-test one when every obstacle is run."""
  names = [BASE_CONTROLLER] + [SINGLE_TEST.format(n) for n in procedure_names]
  if set(procedure_names) == set(procedures.NAMES):
    names.append(MULTI_TEST)
  return names


def controller_refs(text, procedure_names):
  """ControllerRefs for --controllers `text` (None: not given).

  None: the study's comparison (`comparison`) among the shipped controllers;
  'all': every shipped controller; else comma-separated specs
  (controllers_lib.resolve), 'all' among them standing for every shipped one.

  Raises:
    ValueError: for an empty list or name, a default controller that is not
      shipped, or a spec resolve refuses.
  """
  if text is None:
    shipped = controllers_lib.shipped_dir()
    names = comparison(procedure_names)
    missing = [n for n in names
               if not os.path.isfile(os.path.join(shipped, n, "controller.json"))]
    if missing:
      raise ValueError(f"the study's comparison for {', '.join(procedure_names)} needs "
                       f"{', '.join(missing)}, which {shipped} does not hold; pass "
                       f"--controllers all (every controller there) or --controllers DIR,... "
                       f"(or set {controllers_lib.CONTROLLERS_VARIABLE})")
    return controllers_lib.resolve([os.path.join(shipped, n) for n in names])
  if not text.strip():
    raise ValueError("--controllers is empty: name controllers, or leave it out for the "
                     "study's comparison, or say --controllers all")
  specs = [spec.strip() for spec in text.split(",")]
  if not all(specs):
    raise ValueError(f"--controllers {text!r} has an empty name between its commas")
  expanded = []
  for spec in specs:
    if spec == ALL:
      expanded.extend(controllers_lib.shipped_specs())
    else:
      expanded.append(spec)
  return controllers_lib.resolve(expanded)


def _parser():
  parser = argparse.ArgumentParser(prog="python -m protocols.run",
                                   description=__doc__.split("\n")[0])
  parser.add_argument("procedure", choices=procedures.NAMES + ("all",))
  parser.add_argument("--controllers", help="comma-separated controller directories, "
                      "python:package.module:factory (an outside controller) or scripted:zero; "
                      "'all': every shipped controller (controllers/ or "
                      "$CASSIE_SUITE_CONTROLLERS); default: framework_blind and "
                      "visual_single_<obstacle> (with all: the four and visual_multi)")
  parser.add_argument("--size", choices=tuple(procedures.SIZES), default=procedures.DEFAULT_SIZE,
                      help="quick: 11 levels x 5 trials; study: 21 x 20; full: the study's "
                      "101 x 50")
  parser.add_argument("--levels", type=int, help="number of difficulty levels (overrides --size)")
  parser.add_argument("--trials", type=int, help="trials per level (overrides --size)")
  parser.add_argument("--workers", type=int, default=None,
                      help="workers at once (default: this machine's cores; with --executor "
                      "ray, the cluster's CPUs)")
  parser.add_argument("--executor", choices=("local", "ray"), default="local",
                      help="local (default): worker processes on this machine; ray: Ray "
                      "actors (pip install -e \".[ray]\"), on a local Ray or the cluster at "
                      "--address")
  parser.add_argument("--address", help="with --executor ray: a running cluster ('auto' or "
                      "HOST:PORT); default: start a local Ray sized to --workers")
  parser.add_argument("--out", default="results")
  parser.add_argument("--seed", type=int, default=0,
                      help="replication seed: N >= 1 gives every trial a fresh seed derived "
                      "from N (a results directory holds one seed); default 0: the study's "
                      "seeds")
  parser.add_argument("--backend", default=DEFAULT_BACKEND,
                      help="module:function making a scene per level (default: the world; "
                      "protocols.trials.fake_world:make_scene is a physics-free stand-in)")
  parser.add_argument("--no-figure", action="store_true")
  parser.add_argument("--quiet", action="store_true", help="no progress bar")
  # dest is not 'procedure': that is the positional apparatus name.
  parser.add_argument("--procedure", dest="design", choices=("sweep", "staircase", "quest"),
                      default="sweep", help="sweep (default): every level, --trials each; "
                      "staircase: the Adolph lab's up-down staircase (protocols.staircase) "
                      "on --levels levels (default 101), at most --trials trials (default 40) "
                      "per controller, one trial at a time (--size, --workers unused); "
                      "quest: QUEST+ (protocols.quest; pip install -e \".[quest]\"), "
                      "the same way")
  return parser


def main(argv=None):
  argv = sys.argv[1:] if argv is None else argv
  parser = _parser()
  args = parser.parse_args(argv)
  for flag in ("levels", "trials", "workers"):
    value = getattr(args, flag)
    if value is not None and value < 1:
      parser.error(f"--{flag} must be at least 1")
  if args.seed < 0:
    parser.error("--seed must be at least 0 (0: the study's seeds)")
  names = procedures.NAMES if args.procedure == "all" else (args.procedure,)
  try:
    _main(args, names, argv)
  except (ValueError, ImportError) as error:
    parser.exit(2, f"protocols.run: {error}\n")
  except OSError as error:  # an --out that cannot be made or written: /sys, /proc, a full disk
    parser.exit(2, f"protocols.run: {sweep.os_message(error)}\n")
  except KeyboardInterrupt:
    parser.exit(130, "\nprotocols.run: interrupted; completed trials are saved, "
                "rerun the same command to resume\n")
  return 0


def _main(args, names, argv):
  """Runs, summarises and draws what main's arguments ask for."""
  runner, staircase = sweep.run, None
  if args.address is not None and args.executor != "ray":
    raise ValueError("--address goes with --executor ray")
  if args.design in ("staircase", "quest"):
    if args.executor != "local":
      raise ValueError(f"a {args.design} runs one trial at a time, each chosen by the last: "
                       "it has no executor but the local one")
    # Either adaptive module: procedure, run and summary alike.
    # (quest.run refuses with an ImportError, exit 2, if questplus is missing.)
    staircase = importlib.import_module(f"protocols.trials.{args.design}")
    procedure_list = [staircase.procedure(n, args.levels, args.trials) for n in names]
    runner = staircase.run
  else:
    procedure_list = [procedures.get(n, args.size, args.levels, args.trials) for n in names]
  procedure_list = [dataclasses.replace(p, replication_seed=args.seed) for p in procedure_list]
  refs = controller_refs(args.controllers, names)
  extra = dict(executor=args.executor, address=args.address) if runner is sweep.run else {}
  rows = runner(procedure_list, refs, args.out, args.workers, args.backend,
                progress=not args.quiet, argv=["protocols.run"] + list(argv), **extra)
  print(sweep.summary(rows))
  if staircase is not None:
    print(staircase.summary(procedure_list, refs, args.out))
  if not args.no_figure:
    from protocols.analysis import figure  # pylint: disable=import-outside-toplevel
    for path in figure.draw(args.out):
      print(f"figure: {path}")


if __name__ == "__main__":
  sys.exit(main())
