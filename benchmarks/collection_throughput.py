"""Collection throughput of the parallel environments vs the bare-MuJoCo bound.

Measures, in one run:
  bound:       bare-MuJoCo control steps/s on one core (the world's
               benchmarks/env_speed.py: same model, same episodes, one
               mj_step x 40 per control step) times the worker count;
  collection:  env steps/s of `agents` collecting with W worker processes and
               the default LSTM policy (one batched jitted call per control
               step), for several environments per worker;
  training:    end-to-end samples/s of whole PPO iterations (collection plus
               learning) with the default config, and the JIT compile time.
The goal of issue 3 is collection >= 70% of the bound. On a machine shared
with other work every figure drops; the load average is printed for that.

  python benchmarks/collection_throughput.py [--task blind] [--workers 2]
      [--envs-per-worker 1,4,16] [--steps 300] [--iterations 1]
"""

import argparse
import functools
import importlib.util
import os
import sys
import time

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, _ROOT)

# Spawned environment workers re-import this script, so only light modules
# are imported here; JAX and the learner come in `_make_agent`.
# pylint: disable=g-import-not-at-top,wrong-import-position
import cassie_suite
from agents import executor
from agents.training import environment_loop
from agents.ppo import mirror
from agents.training import vector_env
from agents.ppo import config as config_lib
# pylint: enable=g-import-not-at-top,wrong-import-position


def bare_and_env_per_core(task: str, steps: int) -> tuple[float, float]:
  """(bare MuJoCo, environment) control steps/s on one core, best of 3."""
  path = os.path.join(_ROOT, 'benchmarks', 'env_speed.py')
  if task == 'blind' and os.path.exists(path):
    spec = importlib.util.spec_from_file_location('env_speed', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if hasattr(module, 'measure'):
      env_sps, bare_sps, _ = module.measure(steps, repeats=3)
      return float(bare_sps), float(env_sps)
    if hasattr(module, 'bare_bound'):
      return float(module.bare_bound(steps)), float('nan')
  import mujoco  # pylint: disable=g-import-not-at-top
  env = cassie_suite.load(task, seed=0)
  env.reset()
  model, data = env.physics.model.ptr, env.physics.data.ptr
  substeps = int(round(env.control_timestep() / model.opt.timestep))
  start = time.perf_counter()
  for _ in range(steps):
    mujoco.mj_step(model, data, substeps)
  return steps / (time.perf_counter() - start), float('nan')


class ActOnly:
  """An agent's actor without its learner: collection alone is timed."""

  def __init__(self, actor):
    self._actor = actor

  def observe_first(self, timestep):
    self._actor.observe_first(timestep)

  def select_action(self, observation):
    return self._actor.select_action(observation)

  def observe(self, action, timestep):
    self._actor.observe(action, timestep)

  def update(self, wait=False):
    pass


def _make_agent(config, envs, factory, seed):
  # pylint: disable=g-import-not-at-top
  from agents.ppo import agent as agent_lib
  return agent_lib.make_agent(config, envs.observation_size, envs.action_size,
                              seed, mirror.mirror_maps_of(factory(seed=0)))


def measure_collection(factory, workers, envs_per_worker, steps, seed=0):
  num_envs = workers * envs_per_worker
  config = config_lib.PPOConfig(num_envs=num_envs, rollout_length=steps + 1,
                                sequence_length=steps + 1, num_minibatches=1)
  seeds = vector_env.environment_seeds(seed, 0, num_envs)
  with vector_env.ParallelEnvironments(factory, seeds, workers) as envs:
    agent = _make_agent(config, envs, factory, seed)
    loop = environment_loop.EnvironmentLoop(envs, ActOnly(agent.actor))
    loop.run(5, seeds)  # Compiles the policy, warms the workers.
    # Best of two, as for the bound: other processes only slow things down.
    results = [loop.run(steps, seeds) for _ in range(2)]
  return max(results, key=lambda r: r['collection_steps_per_second'])


def measure_training(factory, workers, iterations, seed=0):
  config = config_lib.PPOConfig()
  seeds = vector_env.environment_seeds(seed, 0, config.num_envs)
  with vector_env.ParallelEnvironments(factory, seeds, workers) as envs:
    agent = _make_agent(config, envs, factory, seed)
    loop = environment_loop.EnvironmentLoop(envs, agent)
    rows = []
    for iteration in range(iterations + 1):  # The first one pays for JIT.
      started = time.perf_counter()
      result = loop.run(config.rollout_length, vector_env.environment_seeds(
          seed, iteration, config.num_envs))
      result['wall'] = time.perf_counter() - started
      rows.append(result)
  return config, rows


def main():
  parser = argparse.ArgumentParser(
      description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument('--task', default='blind')
  parser.add_argument('--workers', type=int,
                      default=executor.default_num_workers())
  parser.add_argument('--envs-per-worker', default='1,4,16',
                      help='comma-separated; the default config has 32 envs')
  parser.add_argument('--steps', type=int, default=300,
                      help='control steps per environment per measurement')
  parser.add_argument('--iterations', type=int, default=1,
                      help='timed PPO iterations after a warm-up one (0: skip)')
  args = parser.parse_args()
  factory = functools.partial(cassie_suite.load, args.task)

  print(f'load average before: {os.getloadavg()[0]:.2f} on '
        f'{os.cpu_count()} cores (other processes lower every figure)')
  bare, env_alone = bare_and_env_per_core(args.task, 1000)
  bound = bare * args.workers
  print(f'bare MuJoCo: {bare:.0f} control steps/s per core (environment '
        f'alone: {env_alone:.0f}); bound with {args.workers} workers: '
        f'{bound:.0f}')
  for per_worker in [int(v) for v in args.envs_per_worker.split(',')]:
    r = measure_collection(factory, args.workers, per_worker, args.steps)
    rate = r['collection_steps_per_second']
    print(f'collection, {args.workers} workers x {per_worker} envs: '
          f'{rate:.0f} steps/s = {100 * rate / bound:.0f}% of bound (env '
          f'{r["env_seconds"]:.2f} s, policy {r["policy_seconds"]:.2f} s)')
  if args.iterations:
    config, rows = measure_training(factory, args.workers, args.iterations)
    first, timed = rows[0], rows[1:]
    samples = config.samples_per_iteration
    wall = sum(r['wall'] for r in timed)
    print(f'training, default config ({config.num_envs} envs x '
          f'{config.rollout_length} steps = {samples} samples/iteration):')
    print(f'  first iteration (with JIT): {first["wall"]:.1f} s, learner '
          f'{first["learner_seconds"]:.1f} s')
    for r in timed:
      print(f'  iteration: {r["wall"]:.1f} s = env {r["env_seconds"]:.1f} + '
            f'policy {r["policy_seconds"]:.1f} + learner '
            f'{r["learner_seconds"]:.1f}; collection '
            f'{r["collection_steps_per_second"]:.0f} steps/s')
    print(f'  end to end: {samples * len(timed) / wall:.0f} samples/s')
  print(f'load average after: {os.getloadavg()[0]:.2f}')


if __name__ == '__main__':
  main()
