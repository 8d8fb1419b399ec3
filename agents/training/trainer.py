"""Training runs: collect with the parallel environments, learn, checkpoint.

`train()` is the whole run behind `python -m agents.train` (see there for the
work directory's contents). Every iteration starts all environments from
episodes seeded by (seed, iteration) and all sampling keys derive from the
same two numbers, so `resume=True` continues exactly where an uninterrupted
run would be.
"""

import csv
import dataclasses
import glob
import json
import math
import os
import time
from typing import Callable, Optional, Sequence

import numpy as np

import agents
from agents.controllers import checkpoint
from agents.controllers import controller as controller_lib
from agents.training import environment_loop
from agents.training import loggers
from agents.ppo import mirror as mirror_lib
from agents.controllers import new_inputs
from agents.controllers import observations
from agents.training import plotting
from agents.training import progress as progress_lib
from agents.controllers import composition
from agents.controllers import residual
from agents.training import vector_env
from agents.ppo import agent as agent_lib
from agents.ppo import config as config_lib

METRICS_NAME = 'metrics.csv'
CURVE_NAME = 'learning_curve.png'
SUCCESS_CURVE_NAME = 'success_curve.png'
EVAL_NAME = 'eval.json'
# One JSON line per iteration: how its episodes ended and what each reward
# term paid per step (where the task tells them).
EPISODES_NAME = 'episodes.jsonl'
# Kept checkpoints at fixed sample counts (`snapshot_samples`), for testing
# a controller at several points of its training.
SNAPSHOT_DIR = 'snapshots'

METRIC_FIELDS = (
    'iteration', 'samples', 'elapsed_seconds', 'episode_return',
    'episode_length', 'episodes_ended', 'steps_per_second',
    'collection_steps_per_second', 'env_seconds', 'policy_seconds',
    'learner_seconds', 'policy_loss', 'value_loss', 'entropy', 'mirror_loss',
    'approx_kl', 'clip_fraction', 'explained_variance', 'updates_applied',
    'early_stopped', 'minibatch_kl', 'grad_cosine', 'actor_grad_norm',
    'critic_grad_norm', 'grad_clipped', 'learning_rate')


def _load_for_resume(path: str, template: dict, config, expect: dict):
  """The learner state of `path`, checked against this run's settings.

  Its config is compared with the fields filled in, so that a config field
  added after the run was written (at its default) does not block a resume;
  a learner entry added since (the adaptive rate's scale) starts at its
  fresh value.
  """
  flat, metadata = checkpoint.load(path, expect=expect)
  if 'training_state' in metadata or not any(k.startswith('params/critic/') for k in flat):
    raise checkpoint.CheckpointError(
        f'{path} holds a policy alone (training state: '
        f'{metadata.get("training_state", "absent")}): a run cannot go on from it; '
        'resume from the run directory that trained it')
  recorded = config_lib.PPOConfig.from_dict(metadata.get('config') or {}).to_dict()
  if json.loads(json.dumps(recorded)) != json.loads(json.dumps(config.to_dict())):
    raise checkpoint.CheckpointError(
        f'{path}: metadata \'config\' is {metadata.get("config")!r}, expected '
        f'{config.to_dict()!r}')
  template = {k: v for k, v in template.items()
              if any(key == k or key.startswith(k + '/') for key in flat)}
  return checkpoint.unflatten_like(template, flat, source=path), metadata


def _truncate_metrics(path: str, iterations: int) -> None:
  """Drops rows past the checkpoint, so a resumed run does not repeat rows.

  The kept rows go to a temporary file that replaces the old one in one
  step: a kill at any moment leaves the old rows or the new, never neither.
  """
  if not os.path.exists(path):
    return
  with open(path, newline='') as f:
    reader = csv.DictReader(f)
    # This version's columns (a run written before a column was added gets
    # it, empty, as the logger appending next expects), then any others kept.
    fields = list(METRIC_FIELDS) + [c for c in reader.fieldnames or () if c not in METRIC_FIELDS]
    rows = [r for r in reader if _iteration(r.get('iteration')) <= iterations]
  with open(path + '.tmp', 'w', newline='') as f:
    writer = csv.DictWriter(f, fieldnames=fields)
    writer.writeheader()
    writer.writerows(rows)
    f.flush()
    os.fsync(f.fileno())
  os.replace(path + '.tmp', path)


def _iteration(text) -> float:
  """A row's iteration; a row torn by a crash mid-write counts as past any checkpoint."""
  try:
    return int(text)
  except (TypeError, ValueError):
    return math.inf


def _start_clean(workdir: str, metrics_path: str, episodes_path: str) -> None:
  """Before a run that starts from iteration 0: rows of an earlier run that
  died before its first checkpoint would be repeated by this one's, so they
  go; so do temporary files of a checkpoint save that was killed."""
  for path in (metrics_path, episodes_path):
    if os.path.exists(path):
      os.remove(path)
  _remove_stale_temporaries(workdir)


def _remove_stale_temporaries(workdir: str) -> None:
  """Deletes what a killed checkpoint.save leaves (.NAME.XXXX.tmp beside the
  checkpoint or a snapshot), and a killed row truncation's .tmp: nothing
  else writes them, and one run holds a work directory at a time."""
  patterns = ('.*.npz.*.tmp', os.path.join(SNAPSHOT_DIR, '.*.npz.*.tmp'),
              METRICS_NAME + '.tmp', EPISODES_NAME + '.tmp')
  for pattern in patterns:
    for path in glob.glob(os.path.join(glob.escape(workdir), pattern)):
      os.remove(path)


def _truncate_episodes(path: str, iterations: int) -> None:
  """Drops lines past the checkpoint, as `_truncate_metrics` does for rows."""
  if not os.path.exists(path):
    return
  lines = []
  with open(path) as f:
    for line in f:
      try:
        kept = json.loads(line)['iteration'] <= iterations
      except (json.JSONDecodeError, KeyError, TypeError):
        kept = False  # a line torn by a crash mid-write
      if kept:
        lines.append(line if line.endswith('\n') else line + '\n')
  with open(path + '.tmp', 'w') as f:
    f.writelines(lines)
  os.replace(path + '.tmp', path)


def warm_start(learner, path: str, observation_size: int, action_size: int,
               blind_sha256: Optional[str] = None,
               keep_optimizer: bool = True,
               layout: Optional[Sequence] = None, privileged_size: int = 0) -> dict:
  """Starts `learner` from another run's network parameters and observation
  statistics (a curriculum stage); its iteration count starts afresh.
  Returns the record kept in this run's checkpoints.

  With `keep_optimizer` Adam's moment estimates come along too. A fresh
  Adam's first updates are sign steps of the full learning rate on every
  weight (its second-moment estimate is one gradient squared), and on a
  trained gait at a small exploration std they broke it within a few
  iterations (docs/training_log.md, stage 20). The learning rate itself is the
  config's, not the source's.

  With `layout` (this run's observation, (name, size) pairs), the source's
  observation may lack some of its names: those inputs start with zero
  weights (`new_inputs`), so the stage starts as its source. Its critic
  must read as many privileged values as this run's (`privileged_size`).
  """
  path = controller_lib.resolve_checkpoint_path(path)
  flat, metadata = checkpoint.load(path, expect={'action_size': action_size})
  if int(metadata.get('privileged_size', 0)) != privileged_size:
    raise checkpoint.CheckpointError(
        f'{path}: its critic reads {metadata.get("privileged_size", 0)} privileged values, '
        f'this run\'s {privileged_size}; a stage keeps the privileged_observations option')
  added = []
  if metadata.get('observation_size') != observation_size:
    source_layout = metadata.get('observation_layout')
    if layout is None or not source_layout:
      raise checkpoint.CheckpointError(
          f'{path}: observation size {metadata.get("observation_size")}, '
          f'this run\'s is {observation_size}')
    added = new_inputs.added_names(source_layout, layout)
    flat = new_inputs.widen(flat, checkpoint.flatten_tree(learner.save()),
                            source_layout, layout, source=path)
  recorded = (metadata.get('blind') or {}).get('sha256')
  if recorded != blind_sha256:
    raise checkpoint.CheckpointError(
        f'{path}: trained on blind controller sha256 {recorded}, this run '
        f'uses {blind_sha256}')
  template = learner.save()
  wanted = {'params': template['params'], 'normalizer': template['normalizer']}
  if keep_optimizer:
    wanted['opt_state'] = template['opt_state']
  prefixes = tuple(name + '/' for name in wanted)
  try:
    copied = checkpoint.unflatten_like(
        wanted, {k: v for k, v in flat.items() if k.startswith(prefixes)},
        source=path)
  except checkpoint.CheckpointError as error:
    raise checkpoint.CheckpointError(
        f'--init-from: its network does not fit this run\'s ({error})'
        + ('; a different optimiser can start fresh (--fresh-optimizer)'
           if keep_optimizer else '')) from None
  learner.restore(dict(template, **copied))
  before = metadata.get('init_from') or {}
  return {'path': path, 'sha256': checkpoint.file_sha256(path),
          'task': metadata.get('task'),
          'task_overrides': metadata.get('task_overrides'),
          'config': metadata.get('config'), 'seed': metadata.get('seed'),
          'samples': int(metadata.get('samples', 0)),
          'optimizer': 'carried' if keep_optimizer else 'fresh',
          **({'added_inputs': added} if added else {}),
          # Everything behind these parameters, earlier stages included.
          'total_samples': int(metadata.get('samples', 0))
                           + int(before.get('total_samples', 0))}


def evaluate(controller, factory, episodes: int, seed: int) -> dict:
  """Mean return and length of deterministic episodes in a plain dm_env loop."""
  returns, lengths = [], []
  for episode in range(episodes):
    env = factory(seed=seed + episode)
    timestep = env.reset()
    controller.reset()
    total, length = 0.0, 0
    while not timestep.last():
      timestep = env.step(controller.act(timestep))
      total += timestep.reward or 0.0
      length += 1
    returns.append(total)
    lengths.append(length)
    close = getattr(env, 'close', None)
    if callable(close):
      close()
  return {'episodes': episodes, 'episode_return': float(np.mean(returns)),
          'episode_length': float(np.mean(lengths)),
          'returns': returns, 'lengths': lengths}


def train(factory: Callable, task: str, config: config_lib.PPOConfig,
          workdir: str, total_samples: int, seed: int = 0, resume: bool = False,
          num_workers: Optional[int] = None,
          checkpoint_interval_seconds: float = 300.0,
          eval_episodes: int = 3, show_progress: bool = True,
          log: Callable[[str], None] = print,
          task_overrides: Optional[dict] = None,
          blind: Optional[str] = None,
          init_from: Optional[str] = None,
          fresh_optimizer: bool = False,
          snapshot_samples: Optional[int] = None,
          executor: str = 'local', address: Optional[str] = None,
          command_offset: Optional[residual.CommandOffset] = None) -> dict:
  """Runs (or resumes) training; returns the final evaluation summary.

  Args:
    factory: picklable callable, factory(seed=int) -> dm_env.Environment.
    task: the task's name, recorded in (and checked against) checkpoints.
    config: PPO settings (ignored in favour of the checkpoint's on resume,
      which must then match it).
    workdir: where metrics, curve, checkpoint and evaluation go.
    total_samples: control steps to train for (rounded up to iterations).
    seed: the run seed; environments and all sampling derive from it.
    resume: continue from workdir/checkpoint.npz.
    num_workers: rollout workers, each collecting whole rollouts of its block
      of environments (`rollout_workers`; None: one per core, or the Ray
      cluster's CPUs), or 0: all in this process. A count gives the same
      result every time; counts agree to float32 rounding.
    checkpoint_interval_seconds: minimum time between checkpoints.
    eval_episodes: deterministic evaluation episodes at the end (0: none).
    show_progress: draw the progress bar on stderr.
    log: where one-line messages go.
    task_overrides: the keyword overrides `factory` passes to the task (e.g.
      {'min_reward': 0.4}), recorded in (and checked against) checkpoints.
    blind: a blind controller (checkpoint or run directory): train a residual
      on it, frozen (`residual`); its path and checksum are recorded and
      must match on resume.
    init_from: a checkpoint (file or run directory) whose parameters and
      observation statistics start this new run (`warm_start`), recorded
      with the samples behind it. Not with `resume`.
    fresh_optimizer: with `init_from`, start Adam afresh instead of
      carrying the source's moment estimates over.
    snapshot_samples: keep a checkpoint in workdir/snapshots/SAMPLES.npz
      at the first iteration past each multiple of this many samples.
    executor: 'local' (processes here) or 'ray' (Ray actors); a run resumes
      on either. address: with 'ray', a cluster ('auto' or HOST:PORT), or
      None for a local Ray sized to `num_workers`.
    command_offset: with `blind`, one more residual output offsetting a
      command input of the base (`residual.CommandOffset`; not the study's
      action space), recorded; on resume it must be the recorded one.
  """
  _check_request(executor, address, blind, command_offset, resume, init_from)
  config.validate()
  paths = _RunPaths.of(workdir, resume)
  run = _set_up(factory, task, config, paths, seed, dict(task_overrides or {}), blind,
                command_offset, log)
  if init_from is not None:
    run.stage = warm_start(run.agent.learner, init_from, run.observation_size, run.action_size,
                           run.frozen.sha256 if run.frozen else None, not fresh_optimizer,
                           list(run.layout.items()), run.privileged_size)
    log(f'started from {run.stage["path"]} ({run.stage["total_samples"]} samples behind it)')
  if resume:
    _resume(run, log)
  else:
    # No checkpoint (checked above): any rows here are a crashed run's.
    _start_clean(workdir, paths.metrics, paths.episodes)
  run.agent.actor.update()
  _train_iterations(run, factory, total_samples, num_workers, executor, address, show_progress,
                    checkpoint_interval_seconds, snapshot_samples, log)
  summary = {'task': task, 'seed': seed, 'iterations': run.agent.learner.iteration,
             'samples': run.samples}
  if eval_episodes > 0:
    summary['evaluation'] = evaluate(agents.load_controller(paths.checkpoint), factory,
                                     eval_episodes, seed=10_000 + seed)
    with open(os.path.join(workdir, EVAL_NAME), 'w') as f:
      json.dump(summary, f, indent=2)
    log(f'deterministic evaluation ({eval_episodes} episodes): return '
        f'{summary["evaluation"]["episode_return"]:.3f}, length '
        f'{summary["evaluation"]["episode_length"]:.1f}')
  return summary


# --- The run's steps, in the order train() takes them. ------------------------------

def _check_request(executor, address, blind, command_offset, resume, init_from):
  """Refuses a contradictory request before anything is read or written."""
  if executor not in ('local', 'ray'):
    raise ValueError(f"executor must be 'local' or 'ray', got {executor!r}")
  if address is not None and executor != 'ray':
    raise ValueError("an address is a Ray cluster's: it goes with executor 'ray'")
  if executor == 'ray':
    from agents import ray_runtime  # pylint: disable=import-outside-toplevel
    ray_runtime.import_ray()  # a clear error before anything is written
  if command_offset is not None and blind is None:
    raise ValueError('a command offset is a residual\'s output: it needs a blind controller')
  if init_from is not None and resume:
    raise ValueError('init_from starts a new run; a resumed run already has '
                     'its parameters')


@dataclasses.dataclass(frozen=True)
class _RunPaths:
  """Where a run keeps its files."""
  workdir: str
  checkpoint: str
  metrics: str
  episodes: str

  @classmethod
  def of(cls, workdir, resume):
    """The run's paths in `workdir` (made if need be); a checkpoint there
    only with `resume`, and `resume` only with a checkpoint."""
    os.makedirs(workdir, exist_ok=True)
    paths = cls(workdir, os.path.join(workdir, agents.CHECKPOINT_NAME),
                os.path.join(workdir, METRICS_NAME), os.path.join(workdir, EPISODES_NAME))
    if os.path.exists(paths.checkpoint) and not resume:
      raise FileExistsError(
          f'{paths.checkpoint} exists: pass --resume to continue that run, or '
          'choose another --workdir')
    if resume and not os.path.exists(paths.checkpoint):
      raise FileNotFoundError(f'--resume: no checkpoint at {paths.checkpoint}')
    return paths


@dataclasses.dataclass
class _Run:
  """One training run once set up: what it trains, on what, and where."""
  task: str
  config: config_lib.PPOConfig
  paths: _RunPaths
  seed: int
  task_overrides: dict
  layout: dict  # the actor's observation
  env_action_size: int
  action_size: int  # the networks' (and checkpoints'): a residual's outputs
  mirror_maps: object
  frozen: object  # residual.FrozenBlind or None
  offset_record: Optional[dict]
  agent: object
  # Values after the actor's observation that only an asymmetric critic reads.
  privileged_size: int = 0
  stage: Optional[dict] = None  # the warm start's record
  elapsed_before: float = 0.0
  started: float = dataclasses.field(default_factory=time.perf_counter)
  # The environments' difficulty curricula: as the checkpoint resumed from
  # recorded them, and the batch that collects (in-process or the workers').
  curricula: Optional[list] = None
  environments: object = None

  @property
  def observation_size(self):
    return sum(self.layout.values())

  @property
  def samples(self):
    return self.agent.learner.iteration * self.config.samples_per_iteration

  def elapsed(self):
    return self.elapsed_before + time.perf_counter() - self.started


def _set_up(factory, task, config, paths, seed, task_overrides, blind, command_offset, log):
  """Probes the task's spaces and builds the agent (on the frozen base, if any)."""
  probe = factory(seed=seed)
  layout, privileged_size = observations.split_privileged(
      observations.observation_layout(probe.observation_spec()))
  env_action_size = int(np.prod(probe.action_spec().shape))
  mirror_maps = mirror_lib.mirror_maps_of(probe)
  episode_steps = getattr(getattr(probe, 'task', None), 'time_limit_steps', None)
  if episode_steps is not None and config.rollout_length < episode_steps:
    # Every iteration starts fresh episodes, so nothing past the rollout's
    # end is ever lived: a policy trained so meets its first fall there.
    log(f'warning: rollout_length {config.rollout_length} is shorter than '
        f'the episode limit ({episode_steps} steps): training sees only the '
        f'first {config.rollout_length} steps of every episode')
  close = getattr(probe, 'close', None)
  if callable(close):
    close()
  frozen = (composition.load_frozen_base(blind, layout, env_action_size, command_offset)
            if blind is not None else None)
  if command_offset is not None:
    mirror_maps = residual.mirror_with_offset(mirror_maps, command_offset, layout)
  action_size = frozen.residual_action_size if frozen else env_action_size
  agent = agent_lib.make_agent(config, sum(layout.values()), action_size, seed, mirror_maps,
                               frozen, privileged_size)
  return _Run(task=task, config=config, paths=paths, seed=seed, task_overrides=task_overrides,
              layout=layout, env_action_size=env_action_size, action_size=action_size,
              mirror_maps=mirror_maps, frozen=frozen,
              offset_record=command_offset.to_dict() if command_offset is not None else None,
              agent=agent, privileged_size=privileged_size)


def _resume(run, log):
  """Restores the checkpoint after checking it is this run's, and cuts the
  logs back to it."""
  path = run.paths.checkpoint
  # Before the shapes are compared: the offset is what changes them.
  recorded_offset = checkpoint.read_metadata(path).get('command_offset')
  if recorded_offset != run.offset_record:
    raise checkpoint.CheckpointError(
        f'{path}: trained with command offset {recorded_offset}, '
        f'resumed with {run.offset_record}')
  state, metadata = _load_for_resume(
      path, run.agent.learner.save(), run.config,
      expect={'task': run.task, 'seed': run.seed,
              'task_overrides': json.loads(json.dumps(run.task_overrides)),
              'observation_size': run.observation_size, 'action_size': run.action_size,
              **_privileged_record(run)})
  recorded = (metadata.get('blind') or {}).get('sha256')
  frozen = run.frozen
  if recorded != (frozen.sha256 if frozen else None):
    raise checkpoint.CheckpointError(
        f'{path}: trained on blind controller sha256 {recorded}, '
        f'resumed with {frozen.path if frozen else "none"} (sha256 '
        f'{frozen.sha256 if frozen else None})')
  run.agent.learner.restore(state)
  run.stage = metadata.get('init_from')
  run.curricula = metadata.get('curricula')
  run.elapsed_before = float(metadata.get('elapsed_seconds', 0.0))
  _remove_stale_temporaries(run.paths.workdir)
  _truncate_metrics(run.paths.metrics, run.agent.learner.iteration)
  _truncate_episodes(run.paths.episodes, run.agent.learner.iteration)
  log(f'resumed {path} at iteration {run.agent.learner.iteration}')


def _privileged_record(run):
  """The size of the critic's privileged values, where there are any: the
  normaliser's statistics are that much longer than the actor's input."""
  return {'privileged_size': run.privileged_size} if run.privileged_size else {}


def _save_checkpoint(run, path=None):
  """The learner's state and the run's record at `path` (default: the run's
  checkpoint, which also redraws the curves)."""
  path = path or run.paths.checkpoint
  learner = run.agent.learner
  checkpoint.save(path, learner.save(), {
      'task': run.task, 'task_overrides': run.task_overrides,
      'config': run.config.to_dict(), 'seed': run.seed,
      'samples': run.samples, 'iterations': learner.iteration,
      'elapsed_seconds': run.elapsed(),
      # A list, not a dict: JSON key sorting must not reorder it.
      'observation_layout': [[k, v] for k, v in run.layout.items()],
      'observation_size': run.observation_size, 'action_size': run.action_size,
      'mirror_loss': learner.uses_mirror, **_privileged_record(run),
      **({'blind': run.frozen.record()} if run.frozen else {}),
      **({'command_offset': run.offset_record} if run.offset_record else {}),
      **_curricula_record(run),
      **({'init_from': run.stage,
          'total_samples': run.samples + run.stage['total_samples']} if run.stage else {})})
  if path != run.paths.checkpoint:
    return
  title = f'{run.task} (seed {run.seed})'
  plotting.plot_learning_curve(run.paths.metrics, os.path.join(run.paths.workdir, CURVE_NAME),
                               title=title)
  if os.path.exists(run.paths.episodes):
    plotting.plot_success_curve(run.paths.episodes,
                                os.path.join(run.paths.workdir, SUCCESS_CURVE_NAME),
                                title=f'{title}: training episodes crossed')


def _curricula_record(run):
  """{'curricula': each environment's curriculum state} where any has one
  (once the environments are closed: as they were at the last save)."""
  if run.environments is not None:
    states = run.environments.curriculum_states()
    run.curricula = states if any(state is not None for state in states) else None
  return {'curricula': run.curricula} if run.curricula else {}


def _train_iterations(run, factory, total_samples, num_workers, executor, address,
                      show_progress, checkpoint_interval_seconds, snapshot_samples, log):
  """From the learner's iteration up to `total_samples` (rounded up to whole
  iterations), with the progress bar and the environments closed at the end."""
  per_iteration = run.config.samples_per_iteration
  total_iterations = max(1, math.ceil(total_samples / per_iteration))
  start_iteration = run.agent.learner.iteration
  bar = (progress_lib.ProgressBar(total_iterations * per_iteration,
                                  initial=start_iteration * per_iteration)
         if show_progress else None)
  run.started = time.perf_counter()
  environments, loop = _collection(run, factory, num_workers, executor, address, bar)
  if run.curricula:
    environments.restore_curricula(run.curricula)  # where the checkpoint left them
  run.environments = environments
  try:
    _iterate(run, loop, range(start_iteration, total_iterations), bar,
             checkpoint_interval_seconds, snapshot_samples)
  finally:
    environments.close()
    run.environments = None
    if bar:
      bar.close()
  if start_iteration >= total_iterations:
    log(f'{run.paths.checkpoint} already holds {start_iteration} iterations '
        f'(>= {total_iterations}); nothing to train')


def _collection(run, factory, num_workers, executor, address, bar):
  """(the environments: to close, and to ask for their curricula; the loop
  that collects one iteration's rollout)."""
  config = run.config
  start = run.agent.learner.iteration
  first_seeds = vector_env.environment_seeds(run.seed, start, config.num_envs)
  if executor == 'ray' or num_workers != 0:
    # Workers collect whole rollouts of their blocks (agents.training.rollout_workers).
    from agents.training import rollout_workers  # pylint: disable=import-outside-toplevel
    spec = rollout_workers.WorkerSpec(
        factory=factory, config=config, observation_size=run.observation_size,
        privileged_size=run.privileged_size,
        action_size=run.env_action_size, layout=dict(run.layout), seed=run.seed,
        mirror_maps=run.mirror_maps if run.agent.learner.uses_mirror else None,
        blind=(run.frozen.path, run.frozen.sha256) if run.frozen else None,
        command_offset=run.offset_record)
    pool = rollout_workers.RolloutPool(spec, first_seeds, num_workers, executor, address)
    return pool, rollout_workers.WorkerLoop(run.agent, pool, config.rollout_length)
  # All environments and the actor in this process, stepped together.
  environments = vector_env.InProcessEnvironments(factory, first_seeds)
  # While an iteration collects, the learner's count is the iterations before it.
  step_callback = (lambda n: bar.update(run.samples + n)) if bar else None
  loop = environment_loop.EnvironmentLoop(environments, run.agent, step_callback=step_callback)
  return environments, loop


def _iterate(run, loop, iterations, bar, checkpoint_interval_seconds, snapshot_samples):
  """Collects and learns for `iterations`; logs each; checkpoints on time,
  at each snapshot and at the end."""
  config, per_iteration = run.config, run.config.samples_per_iteration
  metrics_log = loggers.CSVLogger(run.paths.metrics, METRIC_FIELDS)
  last_save = time.perf_counter()
  try:
    for iteration in iterations:
      result = loop.run(config.rollout_length, vector_env.environment_seeds(
          run.seed, iteration, config.num_envs))
      row = {k: result[k] for k in METRIC_FIELDS if k in result}
      row.update({k: run.agent.last_metrics.get(k, math.nan)
                  for k in METRIC_FIELDS if k not in row})
      row.update(iteration=iteration + 1, samples=(iteration + 1) * per_iteration,
                 elapsed_seconds=run.elapsed())
      metrics_log.write(row)
      _log_episodes(run.paths.episodes, row, result)
      if snapshot_samples and (row['samples'] // snapshot_samples
                               > (row['samples'] - per_iteration) // snapshot_samples):
        _save_checkpoint(run, os.path.join(run.paths.workdir, SNAPSHOT_DIR,
                                           f'{row["samples"]}.npz'))
      if bar:
        bar.set_results(result['episode_return'], result['episode_length'])
        bar.update((iteration + 1) * per_iteration, force=True)
      if (time.perf_counter() - last_save >= checkpoint_interval_seconds
          or iteration + 1 == iterations.stop):
        _save_checkpoint(run)
        last_save = time.perf_counter()
  finally:
    metrics_log.close()


def _log_episodes(path, row, result):
  """One line of episodes.jsonl: how this iteration's episodes ended."""
  if result.get('end_reasons') or result.get('reward_terms'):
    with open(path, 'a') as f:
      f.write(json.dumps({'iteration': row['iteration'], 'samples': row['samples'],
                          'end_reasons': result['end_reasons'],
                          'success': result.get('success') or {},
                          'reward_terms': result['reward_terms']}) + '\n')
