"""Training runs: collect with the parallel environments, learn, checkpoint.

`train()` is the whole run behind `python -m agents.train` (see there for the
work directory's contents). Every iteration starts all environments from
episodes seeded by (seed, iteration) and all sampling keys derive from the
same two numbers, so `resume=True` continues exactly where an uninterrupted
run would be.
"""

import csv
import glob
import json
import math
import os
import time
from typing import Callable, Optional, Sequence

import numpy as np

import agents
from agents import checkpoint
from agents import controller as controller_lib
from agents import environment_loop
from agents import loggers
from agents import mirror as mirror_lib
from agents import new_inputs
from agents import observations
from agents import plotting
from agents import progress as progress_lib
from agents import composition
from agents import residual
from agents import vector_env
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
               layout: Optional[Sequence] = None) -> dict:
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
  weights (`new_inputs`), so the stage starts as its source.
  """
  path = controller_lib.resolve_checkpoint_path(path)
  flat, metadata = checkpoint.load(path, expect={'action_size': action_size})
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
    num_workers: rollout workers (`agents.rollout_workers`: each collects
      whole rollouts of its block of the environments with its own copy of
      the acting step; None: one per core, or with 'ray' the cluster's
      CPUs), or 0: every environment and the actor in this process. A given
      count gives the same result every time; different counts agree to
      float32 rounding.
    checkpoint_interval_seconds: minimum time between checkpoints.
    eval_episodes: deterministic evaluation episodes at the end (0: none).
    show_progress: draw the progress bar on stderr.
    log: where one-line messages go.
    task_overrides: the keyword overrides `factory` passes to the task (e.g.
      {'min_reward': 0.4}), recorded in (and checked against) checkpoints.
    blind: a blind controller's checkpoint (file or run directory): train a
      residual controller on it, frozen (`agents.residual`). Checkpoints
      record its path and checksum; on resume it must be the same file
      content as recorded.
    init_from: a checkpoint (file or run directory) whose network
      parameters and observation statistics start this new run
      (`warm_start`): a curriculum stage with its own task overrides and
      config. Its record, with the samples behind it, is kept in this run's
      checkpoints. Not with `resume`.
    fresh_optimizer: with `init_from`, start Adam afresh instead of
      carrying the source's moment estimates over.
    snapshot_samples: keep a checkpoint in workdir/snapshots/SAMPLES.npz
      at the first iteration past each multiple of this many samples.
    executor: 'local' (the workers are processes here) or 'ray' (Ray
      actors). Checkpoints depend on neither: a run resumes on either.
    address: with 'ray', a running cluster ('auto' or HOST:PORT); None
      starts a local Ray sized to `num_workers`.
    command_offset: with `blind`, the residual has one more output, which
      offsets one of the blind controller's command inputs
      (`agents.residual.CommandOffset`; not the study's action space).
      Recorded in checkpoints; on resume it must be the recorded one.
  """
  if executor not in ('local', 'ray'):
    raise ValueError(f"executor must be 'local' or 'ray', got {executor!r}")
  if address is not None and executor != 'ray':
    raise ValueError("an address is a Ray cluster's: it goes with executor 'ray'")
  if executor == 'ray':
    from agents import ray_runtime  # pylint: disable=import-outside-toplevel
    ray_runtime.import_ray()  # a clear error before anything is written
  if command_offset is not None and blind is None:
    raise ValueError('a command offset is a residual\'s output: it needs a blind controller')
  task_overrides = dict(task_overrides or {})
  config.validate()
  os.makedirs(workdir, exist_ok=True)
  checkpoint_path = os.path.join(workdir, agents.CHECKPOINT_NAME)
  metrics_path = os.path.join(workdir, METRICS_NAME)
  episodes_path = os.path.join(workdir, EPISODES_NAME)
  if os.path.exists(checkpoint_path) and not resume:
    raise FileExistsError(
        f'{checkpoint_path} exists: pass --resume to continue that run, or '
        'choose another --workdir')
  if resume and not os.path.exists(checkpoint_path):
    raise FileNotFoundError(f'--resume: no checkpoint at {checkpoint_path}')

  probe = factory(seed=seed)
  layout = observations.observation_layout(probe.observation_spec())
  observation_size = sum(layout.values())
  action_size = int(np.prod(probe.action_spec().shape))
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

  frozen = (composition.load_frozen_base(blind, layout, action_size, command_offset)
            if blind is not None else None)
  if command_offset is not None:
    mirror_maps = residual.mirror_with_offset(mirror_maps, command_offset, layout)
  env_action_size = action_size
  # The networks' (and checkpoints') action size: the residual's outputs.
  action_size = frozen.residual_action_size if frozen else action_size
  agent = agent_lib.make_agent(config, observation_size, action_size, seed,
                               mirror_maps, frozen)
  offset_record = command_offset.to_dict() if command_offset is not None else None
  elapsed_before = 0.0
  if init_from is not None and resume:
    raise ValueError('init_from starts a new run; a resumed run already has '
                     'its parameters')
  stage = None
  if init_from is not None:
    stage = warm_start(agent.learner, init_from, observation_size, action_size,
                       frozen.sha256 if frozen else None,
                       keep_optimizer=not fresh_optimizer,
                       layout=list(layout.items()))
    log(f'started from {stage["path"]} ({stage["total_samples"]} samples '
        'behind it)')
  if resume:
    # Before the shapes are compared: the offset is what changes them.
    recorded_offset = checkpoint.read_metadata(checkpoint_path).get('command_offset')
    if recorded_offset != offset_record:
      raise checkpoint.CheckpointError(
          f'{checkpoint_path}: trained with command offset {recorded_offset}, '
          f'resumed with {offset_record}')
    state, metadata = _load_for_resume(
        checkpoint_path, agent.learner.save(), config,
        expect={'task': task, 'seed': seed,
                'task_overrides': json.loads(json.dumps(task_overrides)),
                'observation_size': observation_size,
                'action_size': action_size})
    recorded = (metadata.get('blind') or {}).get('sha256')
    if recorded != (frozen.sha256 if frozen else None):
      raise checkpoint.CheckpointError(
          f'{checkpoint_path}: trained on blind controller sha256 {recorded}, '
          f'resumed with {frozen.path if frozen else "none"} (sha256 '
          f'{frozen.sha256 if frozen else None})')
    agent.learner.restore(state)
    stage = metadata.get('init_from')
    elapsed_before = float(metadata.get('elapsed_seconds', 0.0))
    _remove_stale_temporaries(workdir)
    _truncate_metrics(metrics_path, agent.learner.iteration)
    _truncate_episodes(episodes_path, agent.learner.iteration)
    log(f'resumed {checkpoint_path} at iteration {agent.learner.iteration}')
  else:
    # No checkpoint (checked above): any rows here are a crashed run's.
    _start_clean(workdir, metrics_path, episodes_path)
  agent.actor.update()

  per_iteration = config.samples_per_iteration
  total_iterations = max(1, math.ceil(total_samples / per_iteration))
  start_iteration = agent.learner.iteration
  metrics_log = loggers.CSVLogger(metrics_path, METRIC_FIELDS)
  bar = (progress_lib.ProgressBar(total_iterations * per_iteration,
                                  initial=start_iteration * per_iteration)
         if show_progress else None)

  def save_checkpoint(path=checkpoint_path):
    checkpoint.save(path, agent.learner.save(), {
        'task': task, 'task_overrides': task_overrides,
        'config': config.to_dict(), 'seed': seed,
        'samples': agent.learner.iteration * per_iteration,
        'iterations': agent.learner.iteration,
        'elapsed_seconds': elapsed_before + time.perf_counter() - started,
        # A list, not a dict: JSON key sorting must not reorder it.
        'observation_layout': [[k, v] for k, v in layout.items()],
        'observation_size': observation_size, 'action_size': action_size,
        'mirror_loss': agent.learner.uses_mirror,
        **({'blind': frozen.record()} if frozen else {}),
        **({'command_offset': offset_record} if offset_record else {}),
        **({'init_from': stage,
            'total_samples': agent.learner.iteration * per_iteration
                             + stage['total_samples']} if stage else {})})
    if path != checkpoint_path:
      return
    plotting.plot_learning_curve(
        metrics_path, os.path.join(workdir, CURVE_NAME),
        title=f'{task} (seed {seed})')
    if os.path.exists(episodes_path):
      plotting.plot_success_curve(episodes_path, os.path.join(workdir, SUCCESS_CURVE_NAME),
                                  title=f'{task} (seed {seed}): training episodes crossed')

  started = time.perf_counter()
  first_seeds = vector_env.environment_seeds(seed, start_iteration, config.num_envs)
  done_before = start_iteration * per_iteration
  if executor == 'ray' or num_workers != 0:
    # Workers collect whole rollouts of their blocks (agents.rollout_workers).
    from agents import rollout_workers  # pylint: disable=import-outside-toplevel
    spec = rollout_workers.WorkerSpec(
        factory=factory, config=config, observation_size=observation_size,
        action_size=env_action_size, layout=dict(layout), seed=seed,
        mirror_maps=mirror_maps if agent.learner.uses_mirror else None,
        blind=(frozen.path, frozen.sha256) if frozen else None,
        command_offset=offset_record)
    pool = (rollout_workers.RayPool(spec, first_seeds, num_workers, address)
            if executor == 'ray' else
            rollout_workers.ProcessPool(spec, first_seeds, num_workers))
    environments = loop = rollout_workers.WorkerLoop(agent, pool, config.rollout_length)
  else:
    # All environments and the actor in this process, stepped together.
    environments = vector_env.InProcessEnvironments(factory, first_seeds)
    loop = environment_loop.EnvironmentLoop(
        environments, agent,
        step_callback=(lambda n: bar.update(done_before + n)) if bar else None)
  try:
    last_save = time.perf_counter()
    for iteration in range(start_iteration, total_iterations):
      done_before = iteration * per_iteration
      result = loop.run(config.rollout_length, vector_env.environment_seeds(
          seed, iteration, config.num_envs))
      row = {k: result[k] for k in METRIC_FIELDS if k in result}
      row.update({k: agent.last_metrics.get(k, math.nan)
                  for k in METRIC_FIELDS if k not in row})
      row.update(iteration=iteration + 1,
                 samples=(iteration + 1) * per_iteration,
                 elapsed_seconds=elapsed_before + time.perf_counter() - started)
      metrics_log.write(row)
      if result.get('end_reasons') or result.get('reward_terms'):
        with open(episodes_path, 'a') as f:
          f.write(json.dumps({'iteration': iteration + 1, 'samples': row['samples'],
                              'end_reasons': result['end_reasons'],
                              'success': result.get('success') or {},
                              'reward_terms': result['reward_terms']}) + '\n')
      if snapshot_samples and (row['samples'] // snapshot_samples
                               > (row['samples'] - per_iteration) // snapshot_samples):
        save_checkpoint(os.path.join(workdir, SNAPSHOT_DIR, f'{row["samples"]}.npz'))
      if bar:
        bar.set_results(result['episode_return'], result['episode_length'])
        bar.update((iteration + 1) * per_iteration, force=True)
      if (time.perf_counter() - last_save >= checkpoint_interval_seconds
          or iteration + 1 == total_iterations):
        save_checkpoint()
        last_save = time.perf_counter()
  finally:
    environments.close()
    metrics_log.close()
    if bar:
      bar.close()
  if start_iteration >= total_iterations:
    log(f'{checkpoint_path} already holds {start_iteration} iterations '
        f'(>= {total_iterations}); nothing to train')

  summary = {'task': task, 'seed': seed, 'iterations': agent.learner.iteration,
             'samples': agent.learner.iteration * per_iteration}
  if eval_episodes > 0:
    controller = agents.load_controller(checkpoint_path)
    summary['evaluation'] = evaluate(controller, factory, eval_episodes,
                                     seed=10_000 + seed)
    with open(os.path.join(workdir, EVAL_NAME), 'w') as f:
      json.dump(summary, f, indent=2)
    log(f'deterministic evaluation ({eval_episodes} episodes): return '
        f'{summary["evaluation"]["episode_return"]:.3f}, length '
        f'{summary["evaluation"]["episode_length"]:.1f}')
  return summary
