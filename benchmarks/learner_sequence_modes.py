"""Learner cost of the two ways to cut rollouts: chunks vs whole episodes.

Collects one rollout of the default config on a task with the initial policy
(early training, when episodes are short falls), then times one learner step
(after compilation) for:
  chunks:   64-step windows with stored LSTM states (no padding);
  episodes: one zero-state sequence per episode padded to the time limit + 1.
It also prints the padding factor (padded steps / real steps) of the
episode cut, which is what the learner pays for.

  python benchmarks/learner_sequence_modes.py [--task blind] [--workers 2]
"""

import argparse
import dataclasses
import functools
import os
import sys
import time


def main():
  parser = argparse.ArgumentParser(
      description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument('--task', default='blind')
  parser.add_argument('--workers', type=int, default=None)
  parser.add_argument('--episode-length', type=int, default=301,
                      help='padded length in episodes mode (time limit + 1)')
  args = parser.parse_args()
  root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
  sys.path.insert(0, root)
  # pylint: disable=g-import-not-at-top
  import numpy as np
  import cassie_suite
  from agents.training import environment_loop
  from agents.ppo import mirror
  from agents.ppo import networks as networks_lib
  from agents.training import vector_env
  from agents.ppo import agent as agent_lib
  from agents.ppo import config as config_lib
  from agents.ppo import learning

  factory = functools.partial(cassie_suite.load, args.task)
  config = config_lib.PPOConfig()
  maps = mirror.mirror_maps_of(factory(seed=0))
  seeds = vector_env.environment_seeds(0, 0, config.num_envs)
  envs = vector_env.make_batched_environment(factory, seeds, args.workers)
  with envs:
    agent = agent_lib.make_agent(config, envs.observation_size,
                                 envs.action_size, 0, maps)
    result = environment_loop.EnvironmentLoop(envs, agent.actor).run(
        config.rollout_length, seeds)
    rollout = agent.actor.take_rollout()
  print(f'rollout: {config.samples_per_iteration} samples, '
        f'{result["episodes_ended"]} episodes ended, mean length '
        f'{result["episode_length"]:.1f}')

  for mode, length in (('chunks', config.sequence_length),
                       ('episodes', args.episode_length)):
    mode_config = dataclasses.replace(config, sequence_mode=mode,
                                      sequence_length=length)
    networks = networks_lib.make_networks(envs.observation_size,
                                          envs.action_size, mode_config)
    learner = learning.PPOLearner(networks, mode_config, 0, maps)
    started = time.perf_counter()
    learner.step(rollout)
    first = time.perf_counter() - started
    batch = learner.make_batch(rollout)
    started = time.perf_counter()
    learner.step(rollout)
    second = time.perf_counter() - started
    padded = int(np.prod(batch.mask.shape))
    real = int(np.asarray(batch.mask).sum())
    print(f'{mode:8s} L={length:3d}: {batch.mask.shape[0]:4d} sequences, '
          f'padding x{padded / real:.2f}; learner step {second:.2f} s '
          f'(first, with JIT: {first:.1f} s)')


if __name__ == '__main__':
  main()
