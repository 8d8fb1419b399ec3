"""Learner step with the layer-wise LSTM unroll against `hk.LSTM`'s, same run.

The learner unrolls actor, mirrored actor and critic over every training
sequence in every epoch. `agents.ppo.networks.unroll` runs each LSTM layer over
the whole sequence, with the input's share of the gates one matrix product
before the scan; the baseline is the same parameters through
`hk.dynamic_unroll` of `hk.DeepRNN([hk.LSTM, ...])` under `hk.ResetCore`,
a product of the concatenated [input, state] at every step.

Both learners get the same synthetic rollout of the task's observation size
(observations, episode starts, rewards drawn at random; the learner's cost
depends on the shapes, not the values) and run every epoch (no KL stop).
It prints the seconds per learner step (after compilation) and the ratio.

  python benchmarks/learner_lstm_unroll.py [--task visual_single_slopes]
      [--repeats 3]
"""

import argparse
import os
import sys
import time


def synthetic_rollout(config, observation_size, action_size, zero_state,
                      seed=0):
  """A Rollout of the config's shape with episodes of ~300 steps."""
  import jax  # pylint: disable=g-import-not-at-top
  import numpy as np  # pylint: disable=g-import-not-at-top
  from agents.ppo import rollout as rollout_lib  # pylint: disable=g-import-not-at-top
  rng = np.random.default_rng(seed)
  steps, envs = config.rollout_length, config.num_envs
  first = rng.random((steps, envs)) < 1 / 300
  first[0] = True
  last = np.roll(first, -1, axis=0)
  last[-1] = False
  chunks = steps // config.sequence_length
  state = zero_state(envs)
  chunk_states = jax.tree.map(
      lambda x: np.broadcast_to(np.asarray(x), (chunks,) + x.shape).copy(),
      state)
  mean = rng.normal(size=(steps, envs, action_size)).astype(np.float32) * 0.1
  log_std = np.full_like(mean, np.log(config.init_std))
  action = mean + np.exp(log_std) * rng.normal(size=mean.shape)
  return rollout_lib.Rollout(
      observation=rng.normal(size=(steps, envs, observation_size)).astype(
          np.float32),
      first=first, last=last, action=action.astype(np.float32), mean=mean,
      log_std=log_std,
      log_prob=np.zeros((steps, envs), np.float32),
      value=rng.normal(size=(steps + 1, envs)).astype(np.float32),
      reward=rng.random((steps, envs)).astype(np.float32),
      discount=np.where(last, 0.0, 1.0).astype(np.float32),
      chunk_states=chunk_states)


def time_learner(unroll, config, observation_size, action_size, maps,
                 repeats):
  from unittest import mock  # pylint: disable=g-import-not-at-top
  from agents.ppo import networks as networks_lib  # pylint: disable=g-import-not-at-top
  from agents.ppo import learning  # pylint: disable=g-import-not-at-top
  with mock.patch.object(networks_lib, 'unroll', unroll):
    networks = networks_lib.make_networks(observation_size, action_size,
                                          config, residual=True)
    learner = learning.PPOLearner(networks, config, 0, maps)
    rollout = synthetic_rollout(config, observation_size, action_size,
                                learner.zero_state)
    learner.step(rollout)  # compiles
    times = []
    for _ in range(repeats):
      started = time.perf_counter()
      learner.step(rollout)
      times.append(time.perf_counter() - started)
  return min(times)


def main():
  parser = argparse.ArgumentParser(
      description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
  parser.add_argument('--task', default='visual_single_slopes')
  parser.add_argument('--repeats', type=int, default=3)
  args = parser.parse_args()
  root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
  sys.path.insert(0, root)
  # pylint: disable=g-import-not-at-top
  import dataclasses
  import numpy as np
  import cassie_suite
  from agents.ppo import mirror
  from agents.ppo import networks as networks_lib
  from agents.controllers import observations
  from agents.ppo import config as config_lib

  env = cassie_suite.load(args.task, seed=0)
  observation_size = sum(observations.observation_layout(
      env.observation_spec()).values())
  action_size = int(np.prod(env.action_spec().shape))
  maps = mirror.mirror_maps_of(env)
  config = dataclasses.replace(config_lib.PPOConfig(), target_kl=None)
  print(f'{args.task}: {observation_size} inputs, {action_size} actions, '
        f'{config.samples_per_iteration} samples per iteration, '
        f'{config.num_epochs} epochs x {config.num_minibatches} minibatches')
  baseline = time_learner(networks_lib.stepwise_unroll, config, observation_size,
                          action_size, maps, args.repeats)
  layerwise = time_learner(networks_lib.unroll, config, observation_size,
                           action_size, maps, args.repeats)
  print(f'hk.LSTM unroll (baseline): {baseline:.2f} s per learner step')
  print(f'layer-wise unroll:          {layerwise:.2f} s per learner step')
  print(f'speed-up: {baseline / layerwise:.2f}x')


if __name__ == '__main__':
  main()
