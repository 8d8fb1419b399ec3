"""The tiny residual run that the rollout-worker tests share (not a test
module): a one-iteration blind base, and the first batch one actor collects
on the whole batch in this process."""

import functools
import os

import jax
import numpy as np
import pytest

import agents
from agents.controllers import composition
from agents.training import environment_loop
from agents.ppo import mirror as mirror_lib
from agents.controllers import observations
from agents.controllers import residual
from agents.training import rollout_workers
from agents.training import trainer
from agents.training import vector_env
from agents.ppo import agent as agent_lib
from agents.ppo import config as config_lib

cassie_suite = pytest.importorskip('cassie_suite')

TINY = dict(num_envs=3, rollout_length=32, sequence_length=16, num_minibatches=1,
            num_epochs=1, hidden_sizes=(8,), critic_hidden_sizes=(8,))
# Flat ground and 10-step episodes: episode starts inside every rollout.
SHORT = functools.partial(cassie_suite.load, 'visual_standard', terrain='flat',
                          time_limit=0.2)
QUIET = dict(eval_episodes=0, show_progress=False, log=lambda _: None)


@pytest.fixture(scope='module')
def blind_path(tmp_path_factory):
  workdir = str(tmp_path_factory.mktemp('blind'))
  trainer.train(functools.partial(cassie_suite.load, 'blind'), 'blind',
                 config_lib.PPOConfig(**TINY), workdir, 1, num_workers=0, **QUIET)
  return os.path.join(workdir, agents.CHECKPOINT_NAME)


def _assert_rollouts_close(local, on_ray):
  for name in local._fields:
    mine, theirs = getattr(local, name), getattr(on_ray, name)
    if name == 'chunk_states':
      for a, b in zip(jax.tree.leaves(mine), jax.tree.leaves(theirs)):
        np.testing.assert_allclose(a, b, atol=1e-4, err_msg=name)
    elif np.asarray(mine).dtype == bool:
      np.testing.assert_array_equal(mine, theirs, err_msg=name)
    else:
      np.testing.assert_allclose(mine, theirs, atol=1e-4, rtol=1e-4, err_msg=name)


def in_process_batch(blind_path, command_offset=None):
  """The first batch as one actor collects it on the whole batch, in this
  process; and what building it took (agent, spec, seeds). With a
  `residual.CommandOffset`, the residual has its extra output."""
  config = config_lib.PPOConfig(**TINY)
  probe = SHORT(seed=0)
  layout = observations.observation_layout(probe.observation_spec())
  size = sum(layout.values())
  mirror_maps = mirror_lib.mirror_maps_of(probe)
  probe.close()
  frozen = composition.load_frozen_base(blind_path, layout, 12, command_offset)
  if command_offset is not None:
    mirror_maps = residual.mirror_with_offset(mirror_maps, command_offset, layout)
  agent = agent_lib.make_agent(config, size, frozen.residual_action_size, 0, mirror_maps,
                               frozen)
  seeds = vector_env.environment_seeds(0, 0, config.num_envs)
  envs = vector_env.InProcessEnvironments(SHORT, seeds)
  environment_loop.EnvironmentLoop(envs, agent.actor).run(config.rollout_length, seeds)
  batch = agent.actor.take_rollout()
  envs.close()
  spec = rollout_workers.WorkerSpec(SHORT, config, size, 12, dict(layout), 0,
                                    mirror_maps if agent.learner.uses_mirror else None,
                                    (frozen.path, frozen.sha256),
                                    command_offset and command_offset.to_dict())
  return batch, agent, spec, seeds


def assert_first_batch_matches(blind_path, make_pool, command_offset=None):
  local, agent, spec, seeds = in_process_batch(blind_path, command_offset)
  loop = rollout_workers.WorkerLoop(agent, make_pool(spec, seeds), TINY['rollout_length'])
  try:
    collected, pieces = loop.collect(seeds)
  finally:
    loop.close()
  assert [p.steps for p in pieces] == [2 * 32, 32]  # blocks of 2 and 1 environments
  assert local.first.sum() >= 2 * TINY['num_envs']  # episodes restarted inside
  # The exploration noise is the batch's, not drawn again per block.
  assert np.abs(local.action - local.mean).max() > 0.01
  _assert_rollouts_close(local, collected)
