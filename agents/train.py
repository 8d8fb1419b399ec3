"""Trains a controller with recurrent PPO.

  python -m agents.train --task blind --samples 2e6 --workdir runs/blind \
      [--resume] [--seed 0] [--num-workers N] [--set field=value ...]
      [--executor local|ray [--address auto|HOST:PORT]]
  python -m agents.train --task visual_combined --samples 2e6 --workdir runs/combined \
      [--blind CONTROLLER|none]

The work directory receives metrics.csv (one row per iteration),
learning_curve.png beside it, episodes.jsonl (per iteration: how episodes
ended and each reward term's mean per step), checkpoint.npz (every few
minutes and at the end) and eval.json (a short deterministic evaluation at
the end). `--resume`
continues from checkpoint.npz with the task options it recorded (an --env
given must repeat them); with the same seed the result is the same as an
uninterrupted run. A visual task trains a residual controller
(`agents.controllers.residual`) on a frozen blind controller: by default the study's,
the shipped controllers/framework_blind (`--blind` names another, `--blind
none` trains a visual policy from scratch); a stage started with --init-from
sits on its source's base. A resumed residual run finds its blind
controller where the checkpoint recorded it unless --blind says otherwise.
`--command-offset LIMIT [--command-offset-gain G] [--command-offset-down D]`
gives the residual one more output, an offset of up to LIMIT m/s (down to
-D m/s if given; G m/s per unit near 0) to the blind controller's
forward-speed command (a documented option beyond the
study's action space; a resumed run keeps its own). `--init-from` starts a new run (a curriculum stage, with its own --env and
--set) from another run's parameters; its config is the source run's, with
the --set fields changed:

  python -m agents.train --task blind --samples 4e6 --workdir runs/stage2 \
      --init-from runs/blind --env 'command_ranges={"modes": {"walk": 1}}'

This module stays light on purpose: environment worker processes are
spawned, and spawning re-imports the main module, so JAX and the learner are
imported only inside `main`.
"""

import argparse
import dataclasses
import functools
import json
import math
import os
import sys
import typing

import agents
from agents.controllers import scripted
from agents.ppo import config as config_lib

# The study's visual controllers are residuals on this shipped blind
# controller: a visual task's default base.
STUDY_BASE = 'framework_blind'
# --blind none: no base (a visual policy from scratch).
NO_BASE = 'none'
# Where the shipped controllers are (one definition, beside the scripted ones).
CONTROLLERS_VARIABLE = scripted.CONTROLLERS_VARIABLE

# ---------------------------------------------------------------------------
# Command line.


def _parse_samples(text: str) -> int:
  try:
    value = float(text)
  except ValueError:
    raise argparse.ArgumentTypeError(
        f'--samples must be a number such as 2e6, got {text!r}') from None
  if not math.isfinite(value) or value < 1:
    raise argparse.ArgumentTypeError(f'--samples must be >= 1, got {text!r}')
  return int(value)


def _non_negative_int(text: str) -> int:
  try:
    value = int(text)
  except ValueError:
    raise argparse.ArgumentTypeError(
        f'expected an integer, got {text!r}') from None
  if value < 0:
    raise argparse.ArgumentTypeError(f'expected an integer >= 0, got {value}')
  return value


def _positive_float(text: str) -> float:
  try:
    value = float(text)
  except ValueError:
    raise argparse.ArgumentTypeError(f'expected a number, got {text!r}') from None
  if not math.isfinite(value) or value <= 0:
    raise argparse.ArgumentTypeError(f'expected a number > 0, got {text!r}')
  return value


def _convert(field: dataclasses.Field, text: str):
  """Parses `text` as the type of a PPOConfig field."""
  kind = typing.get_type_hints(config_lib.PPOConfig)[field.name]
  if typing.get_origin(kind) is typing.Union:  # Optional[float].
    if text.lower() == 'none':
      return None
    kind = next(a for a in typing.get_args(kind) if a is not type(None))
  if kind is bool:
    if text.lower() in ('true', '1', 'yes'):
      return True
    if text.lower() in ('false', '0', 'no'):
      return False
    raise ValueError(f'expected true or false, got {text!r}')
  if typing.get_origin(kind) is tuple:
    item = typing.get_args(kind)[0]
    return tuple(item(v) for v in text.split(',') if v)
  return kind(text)


def config_from_overrides(overrides, base=None) -> config_lib.PPOConfig:
  """PPOConfig with `field=value` overrides applied to `base` (default: the
  defaults) and validated."""
  fields = {f.name: f for f in dataclasses.fields(config_lib.PPOConfig)}
  values = {} if base is None else dataclasses.asdict(base)
  for item in overrides:
    name, sep, text = item.partition('=')
    if not sep:
      raise ValueError(f'--set expects field=value, got {item!r}')
    if name not in fields:
      raise ValueError(f'--set: unknown config field {name!r}; fields: '
                       f'{sorted(fields)}')
    try:
      values[name] = _convert(fields[name], text)
    except ValueError as error:
      raise ValueError(f'--set {name}: {error}') from None
  config = config_lib.PPOConfig(**values)
  config.validate()
  return config


def task_overrides_from(items) -> dict:
  """{'key': value} from `key=value` strings; values read as JSON if they parse.

  A value that opens as a JSON object, array or string must parse: a typo
  in it is reported as such, not passed on as a string.
  """
  overrides = {}
  for item in items:
    key, sep, text = item.partition('=')
    if not sep or not key:
      raise ValueError(f'--env expects key=value, got {item!r}')
    try:
      value = json.loads(text)
    except json.JSONDecodeError as error:
      if text.lstrip().startswith(('{', '[', '"')):
        raise ValueError(f'--env {key}: the value did not parse as JSON ({error}): '
                         f'{text!r}') from None
      value = text
    overrides[key] = tuple(value) if isinstance(value, list) else value
  return overrides


def make_parser() -> argparse.ArgumentParser:
  parser = argparse.ArgumentParser(
      prog='python -m agents.train',
      description='Train a cassie-suite controller with recurrent PPO.')
  parser.add_argument('--task', required=True,
                      help='task name (see cassie_suite.ALL_TASKS)')
  parser.add_argument('--samples', type=_parse_samples, required=True,
                      help='control steps to train for, e.g. 2e6')
  parser.add_argument('--workdir', required=True,
                      help='directory for metrics, curve and checkpoint')
  parser.add_argument('--resume', action='store_true',
                      help='continue from WORKDIR/checkpoint.npz')
  parser.add_argument('--seed', type=_non_negative_int, default=None,
                      help='run seed (default 0; on --resume, the '
                           'checkpoint\'s)')
  parser.add_argument('--num-workers', type=_non_negative_int, default=None,
                      help='rollout worker processes, each collecting whole '
                           'rollouts of its environments (default: one per core; 0: '
                           'every environment and the policy in this process)')
  parser.add_argument('--executor', choices=('local', 'ray'), default='local',
                      help='local (default): rollout worker processes here; ray: rollout '
                           'workers as Ray actors (pip install -e ".[ray]"), each '
                           'collecting whole rollouts, on a local Ray or the cluster '
                           'at --address')
  parser.add_argument('--address', default=None,
                      help='with --executor ray: a running cluster (\'auto\' or '
                           'HOST:PORT); default: start a local Ray sized to '
                           '--num-workers')
  parser.add_argument('--set', action='append', default=[],
                      metavar='FIELD=VALUE',
                      help='override a PPOConfig field (repeatable), e.g. '
                           '--set num_envs=16 --set hidden_sizes=64,64')
  parser.add_argument('--env', action='append', default=[],
                      metavar='KEY=VALUE',
                      help='override of the task, passed to cassie_suite.load '
                           '(repeatable; the value is read as JSON, else a '
                           'string), e.g. --env min_reward=0.4')
  parser.add_argument('--blind', default=None, metavar='CONTROLLER',
                      help='train a residual controller on this frozen blind '
                           'controller (controller directory, run directory or '
                           'checkpoint file). Default for visual tasks: the '
                           'study\'s base, the shipped controllers/'
                           f'{STUDY_BASE} (${CONTROLLERS_VARIABLE}/{STUDY_BASE} if '
                           'set); with --init-from, the source\'s base; on '
                           '--resume, the run\'s own. \'none\': no base, a '
                           'visual policy from scratch')
  parser.add_argument('--command-offset', type=_positive_float, default=None,
                      metavar='LIMIT',
                      help='with a base (--blind, or a visual task\'s default): the '
                           'residual also offsets the blind '
                           'controller\'s forward-speed command, by up to LIMIT '
                           'm/s (not the study\'s action space)')
  parser.add_argument('--command-offset-gain', type=_positive_float, default=1.0,
                      metavar='GAIN',
                      help='with --command-offset: m/s of offset per unit of the '
                           'residual\'s output near 0 (default 1)')
  parser.add_argument('--command-offset-down', type=_positive_float, default=None,
                      metavar='DOWN',
                      help='with --command-offset: the largest offset below 0, m/s '
                           '(default LIMIT), e.g. 0.8 to let the robot stop')
  parser.add_argument('--init-from', default=None, metavar='CHECKPOINT',
                      help='start a new run from this checkpoint\'s network '
                           'parameters and observation statistics (a '
                           'curriculum stage; file or run directory); the '
                           'config is the source\'s, --set changes fields; '
                           'Adam\'s moment estimates come along too')
  parser.add_argument('--fresh-optimizer', action='store_true',
                      help='with --init-from: start Adam afresh (its first '
                           'updates are full-size sign steps)')
  parser.add_argument('--checkpoint-minutes', type=float, default=5.0,
                      help='minutes between checkpoints (default 5)')
  parser.add_argument('--snapshot-every', type=_parse_samples, default=None,
                      metavar='SAMPLES',
                      help='keep a checkpoint in WORKDIR/snapshots/ every this many '
                           'samples (e.g. 2.5e5)')
  parser.add_argument('--eval-episodes', type=_non_negative_int, default=3,
                      help='deterministic evaluation episodes at the end')
  parser.add_argument('--no-progress', action='store_true',
                      help='no progress bar')
  return parser


def study_base() -> str:
  """Where the study's base is: the shipped controllers' framework_blind,
  relative to the current directory where it can be (checkpoints record the
  path as given)."""
  path = os.path.join(scripted.shipped_dir(), STUDY_BASE)
  try:
    return os.path.relpath(path)
  except ValueError:  # another drive
    return os.path.abspath(path)


def default_base(task: str, source: typing.Optional[dict] = None,
                 source_path: typing.Optional[str] = None) -> typing.Optional[str]:
  """The base a new run sits on when --blind is not given.

  The blind task has none; a stage started from `source` (an --init-from
  checkpoint's metadata) sits on its source's base, or on none; any other
  visual run on the study's (`study_base`).

  Raises:
    CheckpointError: the source's base is missing or changed.
    FileNotFoundError: the study's base is not there.
  """
  from agents.controllers import composition  # pylint: disable=g-import-not-at-top
  if task == 'blind':
    return None
  if source is not None:
    return composition.recorded_base(source, source_path) if 'blind' in source else None
  base = study_base()
  if not composition.exists(base):
    raise FileNotFoundError(
        f'a visual task trains a residual on the study\'s base, {STUDY_BASE}, '
        f'which is not at {base}: point ${CONTROLLERS_VARIABLE} at a copy of the '
        f'repository\'s controllers/, name a base with --blind, or train a visual '
        f'policy from scratch with --blind {NO_BASE}')
  return base


def with_interface_of(blind: str, overrides: dict) -> dict:
  """`overrides` plus the blind controller's interface options.

  A residual sees the task through its blind controller, which must be told
  what it was trained on (e.g. `observe_velocity`); --env may repeat such
  an option but not contradict it.
  """
  from agents.controllers import composition  # pylint: disable=g-import-not-at-top
  from agents.controllers import controller as controller_lib  # pylint: disable=g-import-not-at-top
  options = controller_lib.task_options_of(composition.base_policy(blind).metadata)
  for name, value in options.items():
    if name in overrides and overrides[name] != value:
      raise ValueError(f'--env {name}={overrides[name]!r}: the blind controller '
                       f'{blind} was trained with {name}={value!r}')
  return {**options, **overrides}


def main(argv=None) -> int:
  parser = make_parser()
  args = parser.parse_args(argv)
  # Training never renders; without this dm_control probes for a display.
  os.environ.setdefault('MUJOCO_GL', 'disable')
  # pylint: disable=g-import-not-at-top
  from agents.controllers import checkpoint
  from agents.training import trainer
  try:
    import cassie_suite
  except ImportError as error:
    parser.error(f'cannot import cassie_suite ({error}); install the package')
  if args.task not in cassie_suite.ALL_TASKS:
    parser.error(f'unknown task {args.task!r}; choose from '
                 f'{", ".join(cassie_suite.ALL_TASKS)}')
  if ((args.command_offset_gain != 1.0 or args.command_offset_down is not None)
      and args.command_offset is None and not args.resume):
    parser.error('--command-offset-gain and --command-offset-down go with --command-offset')
  try:
    overrides = task_overrides_from(args.env)
    cassie_suite.load(args.task, **overrides).close()  # bad overrides fail here, clearly
  except ValueError as error:
    parser.error(str(error))
  if args.address is not None and args.executor != 'ray':
    parser.error('--address goes with --executor ray')
  if args.fresh_optimizer and not args.init_from:
    parser.error('--fresh-optimizer goes with --init-from (a resumed run '
                 'keeps its optimiser; a first stage has a fresh one)')
  try:
    run = _resumed_run(parser, args, overrides) if args.resume else _new_run(args, overrides)
  except (ValueError, KeyError, checkpoint.CheckpointError) as error:
    parser.error(str(error))
  except FileNotFoundError as error:
    print(f'error: {error}', file=sys.stderr)
    return 2
  if run['command_offset'] is not None and run['blind'] is None:
    parser.error('--command-offset goes with --blind: it is an output of a residual')
  if run['blind'] is not None:
    try:
      run['overrides'] = with_interface_of(run['blind'], run['overrides'])
    except checkpoint.CheckpointError as error:  # e.g. no file there
      print(f'error: {error}', file=sys.stderr)
      return 2
    except ValueError as error:
      parser.error(str(error))
  try:
    trainer.train(
        functools.partial(cassie_suite.load, args.task, **run['overrides']), args.task,
        run['config'], args.workdir, args.samples, seed=run['seed'], resume=args.resume,
        num_workers=args.num_workers,
        checkpoint_interval_seconds=60.0 * args.checkpoint_minutes,
        eval_episodes=args.eval_episodes, show_progress=not args.no_progress,
        task_overrides=run['overrides'], blind=run['blind'], init_from=args.init_from,
        fresh_optimizer=args.fresh_optimizer, snapshot_samples=args.snapshot_every,
        executor=args.executor, address=args.address, command_offset=run['command_offset'])
  except (FileExistsError, FileNotFoundError, ImportError,
          checkpoint.CheckpointError) as error:
    print(f'error: {error}', file=sys.stderr)
    return 2
  except KeyboardInterrupt:
    print(f'\ninterrupted; resume with --resume (last checkpoint: '
          f'{os.path.join(args.workdir, agents.CHECKPOINT_NAME)})', file=sys.stderr)
    return 130
  return 0


def _new_run(args, overrides):
  """A new run's settings: the config from --set (on an --init-from
  source's), the base from --blind or the study's default for the task."""
  # pylint: disable=import-outside-toplevel
  from agents.controllers import checkpoint
  from agents.controllers import controller as controller_lib
  from agents.controllers import residual
  source = source_path = None  # an --init-from checkpoint's metadata, path
  if args.init_from:
    # A stage continues its source's settings; --set says what changes.
    source_path = controller_lib.resolve_checkpoint_path(args.init_from)
    source = checkpoint.read_metadata(source_path)
    config = config_from_overrides(
        args.set, base=config_lib.PPOConfig.from_dict(source['config']))
  else:
    config = config_from_overrides(args.set)
  blind = None if _no_base(args) else args.blind
  if args.blind is None:
    blind = default_base(args.task, source, source_path)
    if blind is not None:
      whose = 'its source\'s' if source else 'the study\'s'
      print(f'{args.task}: a residual on {blind}, {whose} base (--blind {NO_BASE}: '
            'a visual policy from scratch)')
  command_offset = (residual.CommandOffset(limit=args.command_offset,
                                           gain=args.command_offset_gain,
                                           down_limit=args.command_offset_down)
                    if args.command_offset is not None else None)
  return dict(config=config, overrides=overrides, blind=blind, command_offset=command_offset,
              seed=0 if args.seed is None else args.seed)


def _resumed_run(parser, args, overrides):
  """A resumed run's settings, as its checkpoint records them; refuses any
  flag that would change them."""
  # pylint: disable=import-outside-toplevel
  from agents.controllers import checkpoint
  from agents.controllers import composition
  from agents.controllers import residual
  checkpoint_path = os.path.join(args.workdir, agents.CHECKPOINT_NAME)
  # An assisted run cannot resume: the hand fades with each environment's
  # own step count, which the checkpoint does not hold.
  assisted_error = ('--resume cannot continue a run with --env assistance '
                    '(its fade restarts with the environments); start a new '
                    'stage from the checkpoint with --init-from instead')
  if overrides.get('assistance') is not None:
    parser.error(assisted_error)
  if args.init_from:
    parser.error('--init-from starts a new run; it cannot be combined with --resume')
  if args.set:
    parser.error('--set cannot change a run being resumed; its config '
                 'comes from the checkpoint')
  metadata = checkpoint.read_metadata(checkpoint_path)
  config = config_lib.PPOConfig.from_dict(metadata['config'])
  if not args.env:  # the run's own task options, as recorded
    overrides = {k: tuple(v) if isinstance(v, list) else v
                 for k, v in (metadata.get('task_overrides') or {}).items()}
  if overrides.get('assistance') is not None:
    parser.error(assisted_error)
  blind = None if _no_base(args) else args.blind
  if 'blind' in metadata:
    if _no_base(args):
      parser.error(f'--blind {NO_BASE}: {checkpoint_path} is a residual; a '
                   'resumed run keeps its base')
    blind = composition.recorded_base(metadata, checkpoint_path, blind)
  if (args.command_offset is not None or args.command_offset_gain != 1.0
      or args.command_offset_down is not None):
    parser.error('--command-offset cannot change a run being resumed; '
                 'it keeps the one it recorded')
  return dict(config=config, overrides=overrides, blind=blind,
              command_offset=residual.CommandOffset.from_dict(metadata.get('command_offset')),
              seed=int(metadata['seed']) if args.seed is None else args.seed)


def _no_base(args):
  return args.blind is not None and args.blind.lower() == NO_BASE


if __name__ == '__main__':
  sys.exit(main())
