"""Training samples/s on the Ray executor against the local one, same run.

Trains the same residual run (a visual task on a shipped blind base) for a
few iterations with each executor, alternating local and Ray so that a
change of machine load hits both, and reports each executor's end-to-end
samples/s (first iteration left out: it compiles), the Ray/local ratio, and
the split of an iteration into collection and learning. From those it
projects the study's budgets (1e9 samples per single-test controller, 5.5e9
for the others) onto N cluster nodes of C cores: collection scales with the
cores, the learner (one jitted update on the driver, measured here on CPU)
does not, so an iteration takes

    samples_per_iteration / (N * C * per-core collection rate) + learner seconds.

  python benchmarks/ray_executors.py [--task visual_single_slopes]
      [--blind controllers/framework_blind] [--iterations 3] [--rounds 2]
      [--set num_envs=8 --set rollout_length=512] [--cores-per-node 16]
"""

import argparse
import functools
import os
import sys
import tempfile

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, _ROOT)

STUDY_SAMPLES = {'single-test': 1e9, 'standard, multi-test, combined': 5.5e9}


def _run(executor, args, workdir):
  """End-to-end samples/s and seconds per iteration of one short training."""
  # pylint: disable=import-outside-toplevel
  import cassie_suite
  from agents import loggers, train, training
  overrides = train.with_interface_of(args.blind, {})
  config = train.config_from_overrides(args.set)
  training.train(functools.partial(cassie_suite.load, args.task, **overrides), args.task,
                 config, workdir, args.iterations * config.samples_per_iteration,
                 num_workers=args.workers, blind=args.blind, task_overrides=overrides,
                 executor=executor, eval_episodes=0, show_progress=False,
                 log=lambda _: None)
  rows = loggers.read_csv(os.path.join(workdir, training.METRICS_NAME))[1:]
  per_iteration = config.samples_per_iteration
  totals = [per_iteration / float(r['steps_per_second']) for r in rows]
  learner = [float(r['learner_seconds']) for r in rows]
  return {'samples_per_second': per_iteration * len(rows) / sum(totals),
          'iteration_seconds': sum(totals) / len(rows),
          'learner_seconds': sum(learner) / len(rows),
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
  parser.add_argument('--set', action='append', default=[])
  args = parser.parse_args()
  if args.iterations < 2:
    parser.error('--iterations must be at least 2 (the first one compiles)')
  os.chdir(_ROOT)
  os.environ.setdefault('MUJOCO_GL', 'disable')
  results = {'local': [], 'ray': []}
  with tempfile.TemporaryDirectory() as scratch:
    for round_index in range(args.rounds):
      for executor in ('local', 'ray'):
        workdir = os.path.join(scratch, f'{executor}{round_index}')
        results[executor].append(_run(executor, args, workdir))
        print(f'round {round_index} {executor:>5}: '
              f'{results[executor][-1]["samples_per_second"]:7.1f} samples/s', flush=True)
  mean = {k: {f: sum(r[f] for r in v) / len(v) for f in v[0]} for k, v in results.items()}
  ratio = mean['ray']['samples_per_second'] / mean['local']['samples_per_second']
  cores = args.workers or len(os.sched_getaffinity(0))
  print(f'\nload average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores')
  for executor, m in mean.items():
    print(f'{executor:>5}: {m["samples_per_second"]:7.1f} samples/s, '
          f'{m["iteration_seconds"]:5.1f} s per iteration of {m["samples_per_iteration"]}, '
          f'learner {m["learner_seconds"]:4.1f} s')
  print(f'ray / local: {ratio:.3f}')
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
