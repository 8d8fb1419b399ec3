"""Training samples/s on the Ray executor against the local one, same run.

Trains the same residual run (a visual task on a shipped blind base) for a
few iterations three ways, in turn so that a change of machine load hits
all: `stepwise` (environments in worker processes, the policy in the
learner's process, a round trip per control step: the local executor
before rollout workers), `local` (rollout worker processes collecting whole
rollouts) and `ray` (the same workers as Ray actors). It reports each one's
end-to-end samples/s (first iteration left out: it compiles), the ratios, and
the split of an iteration into collection and learning. From those it
projects the study's budgets (1e9 samples per single-test controller, 5.5e9
for the others) onto N cluster nodes of C cores: collection scales with the
cores, the learner (one jitted update on the driver, measured here on CPU)
does not, so an iteration takes

    samples_per_iteration / (N * C * per-core collection rate) + learner seconds.

  python benchmarks/ray_executors.py [--task visual_single_slopes]
      [--blind controllers/framework_blind] [--iterations 3] [--rounds 2]
      [--set num_envs=8 --set rollout_length=512] [--env 'difficulty=[0.0, 0.6]']
      [--executors stepwise,local,ray] [--cores-per-node 16] [--compare-blind]
"""

import argparse
import functools
import os
import sys
import tempfile

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, _ROOT)

STUDY_SAMPLES = {'single-test': 1e9, 'standard, multi-test, combined': 5.5e9}


def _run(executor, args, workdir, task=None):
  """End-to-end samples/s and seconds per iteration of one short training
  (of `task` from scratch if given, else of args.task's residual)."""
  # pylint: disable=import-outside-toplevel
  import cassie_suite
  from agents.training import loggers, trainer
  from agents import train
  blind = None if task else args.blind
  task = task or args.task
  overrides = train.with_interface_of(blind, _task_overrides(args)) if blind else {}
  config = train.config_from_overrides(args.set)
  trainer.train(functools.partial(cassie_suite.load, task, **overrides), task,
                 config, workdir, args.iterations * config.samples_per_iteration,
                 num_workers=args.workers, blind=blind, task_overrides=overrides,
                 executor=executor, eval_episodes=0, show_progress=False,
                 log=lambda _: None)
  rows = loggers.read_csv(os.path.join(workdir, trainer.METRICS_NAME))[1:]
  per_iteration = config.samples_per_iteration
  totals = [per_iteration / float(r['steps_per_second']) for r in rows]
  learner = [float(r['learner_seconds']) for r in rows]
  return {'samples_per_second': per_iteration * len(rows) / sum(totals),
          'iteration_seconds': sum(totals) / len(rows),
          'learner_seconds': sum(learner) / len(rows),
          'samples_per_iteration': per_iteration}


def _task_overrides(args):
  # pylint: disable=import-outside-toplevel
  from agents import train
  return train.task_overrides_from(args.env)


def _run_stepwise(args):
  """The same, collected the way the local executor did before rollout
  workers: environments in worker processes, the policy in the learner's
  process, one round trip per control step (vector_env.ParallelEnvironments)."""
  # pylint: disable=import-outside-toplevel
  import time
  import cassie_suite
  from agents.controllers import composition, observations
  from agents.training import environment_loop, vector_env
  from agents.ppo import mirror
  from agents import train
  from agents.ppo import agent as agent_lib
  overrides = train.with_interface_of(args.blind, _task_overrides(args))
  config = train.config_from_overrides(args.set)
  factory = functools.partial(cassie_suite.load, args.task, **overrides)
  probe = factory(seed=0)
  layout = observations.observation_layout(probe.observation_spec())
  maps = mirror.mirror_maps_of(probe)
  probe.close()
  frozen = composition.load_frozen_base(args.blind, layout, 12)
  agent = agent_lib.make_agent(config, sum(layout.values()), 12, 0, maps, frozen)
  seconds, learner = [], []
  with vector_env.ParallelEnvironments(factory, vector_env.environment_seeds(
      0, 0, config.num_envs), args.workers) as envs:
    loop = environment_loop.EnvironmentLoop(envs, agent)
    for iteration in range(args.iterations):
      started = time.perf_counter()
      row = loop.run(config.rollout_length,
                     vector_env.environment_seeds(0, iteration, config.num_envs))
      if iteration:  # the first one compiles
        seconds.append(time.perf_counter() - started)
        learner.append(row['learner_seconds'])
  per_iteration = config.samples_per_iteration
  return {'samples_per_second': per_iteration * len(seconds) / sum(seconds),
          'iteration_seconds': sum(seconds) / len(seconds),
          'learner_seconds': sum(learner) / len(learner),
          'samples_per_iteration': per_iteration}


def project(per_core_rate, learner_seconds, samples_per_iteration, nodes, cores):
  """Hours for each study budget on `nodes` nodes of `cores` cores."""
  iteration = samples_per_iteration / (nodes * cores * per_core_rate) + learner_seconds
  return {name: budget / samples_per_iteration * iteration / 3600
          for name, budget in STUDY_SAMPLES.items()}


def main():
  parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
  parser.add_argument('--task', default='visual_single_slopes')
  parser.add_argument('--blind', default=os.path.join('controllers', 'framework_blind'))
  parser.add_argument('--iterations', type=int, default=3)
  parser.add_argument('--rounds', type=int, default=2)
  parser.add_argument('--workers', type=int, default=None)
  parser.add_argument('--cores-per-node', type=int, default=16)
  parser.add_argument('--set', action='append', default=[],
                      help='a PPO config field of the visual run (agents.train --set)')
  parser.add_argument('--env', action='append', default=[],
                      help="a task option of the visual run (agents.train --env)")
  parser.add_argument('--executors', default='stepwise,local,ray',
                      help='which of stepwise, local, ray to run (comma-separated)')
  parser.add_argument('--compare-blind', action='store_true',
                      help='also train the blind task (local executor): visual / blind '
                           'samples/s, the throughput target of issue 20')
  args = parser.parse_args()
  if args.iterations < 2:
    parser.error('--iterations must be at least 2 (the first one compiles)')
  os.chdir(_ROOT)
  os.environ.setdefault('MUJOCO_GL', 'disable')
  executors = args.executors.split(',')
  unknown = set(executors) - {'stepwise', 'local', 'ray'}
  if unknown or not executors:
    parser.error(f'--executors: unknown {", ".join(sorted(unknown))}; '
                 'choose from stepwise, local, ray')
  if args.compare_blind and 'local' not in executors:
    parser.error('--compare-blind compares against the local executor: include local')
  results = {executor: [] for executor in executors}
  if args.compare_blind:
    results['blind'] = []  # the blind task from scratch, local executor
  with tempfile.TemporaryDirectory() as scratch:
    for round_index in range(args.rounds):
      for executor in results:
        workdir = os.path.join(scratch, f'{executor}{round_index}')
        if executor == 'stepwise':
          result = _run_stepwise(args)
        elif executor == 'blind':
          result = _run('local', args, workdir, task='blind')
        else:
          result = _run(executor, args, workdir)
        results[executor].append(result)
        print(f'round {round_index} {executor:>5}: '
              f'{results[executor][-1]["samples_per_second"]:7.1f} samples/s', flush=True)
  mean = {k: {f: sum(r[f] for r in v) / len(v) for f in v[0]} for k, v in results.items()}
  cores = args.workers or len(os.sched_getaffinity(0))
  print(f'\nload average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores')
  for executor, m in mean.items():
    print(f'{executor:>5}: {m["samples_per_second"]:7.1f} samples/s, '
          f'{m["iteration_seconds"]:5.1f} s per iteration of {m["samples_per_iteration"]}, '
          f'learner {m["learner_seconds"]:4.1f} s')
  rate = {k: m['samples_per_second'] for k, m in mean.items()}
  if 'ray' in rate and 'local' in rate:
    print(f'ray / local: {rate["ray"] / rate["local"]:.3f}')
  if 'local' in rate and 'stepwise' in rate:
    print(f'local / stepwise: {rate["local"] / rate["stepwise"]:.3f}')
  if 'blind' in mean:
    print(f'visual (local) / blind (local): '
          f'{mean["local"]["samples_per_second"] / mean["blind"]["samples_per_second"]:.3f}')
  if 'ray' not in mean:
    return
  # Per-core collection on Ray: the iteration less its learner, over the cores.
  ray_mean = mean['ray']
  collection = ray_mean['iteration_seconds'] - ray_mean['learner_seconds']
  per_core = ray_mean['samples_per_iteration'] / collection / cores
  print(f'\nRay collection: {per_core:.0f} samples/s per core; projection with the CPU '
        f'learner measured here ({ray_mean["learner_seconds"]:.1f} s per iteration of '
        f'{ray_mean["samples_per_iteration"]}):')
  print(f'{"nodes":>6} ' + ' '.join(f'{name:>32}' for name in STUDY_SAMPLES))
  for nodes in (1, 4, 16, 64):
    hours = project(per_core, ray_mean['learner_seconds'], ray_mean['samples_per_iteration'],
                    nodes, args.cores_per_node)
    print(f'{nodes:>6} ' + ' '.join(f'{h:>30.0f} h' for h in hours.values()))


if __name__ == '__main__':
  main()
