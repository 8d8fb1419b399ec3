"""agents.train on Ray: the first batch is the local executor's to float32
rounding, two iterations agree, and a run resumes across executors (a local
Ray of 2 CPUs, a tiny residual on a one-iteration blind base)."""

import functools
import os

import jax
import numpy as np
import pytest

import agents
from agents import checkpoint
from agents import composition
from agents import environment_loop
from agents import loggers
from agents import mirror as mirror_lib
from agents import observations
from agents import ray_collection
from agents import training
from agents import vector_env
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
  training.train(functools.partial(cassie_suite.load, 'blind'), 'blind',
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


def test_the_first_batch_on_ray_is_the_local_one(blind_path, ray_instance):
  config = config_lib.PPOConfig(**TINY)
  probe = SHORT(seed=0)
  layout = observations.observation_layout(probe.observation_spec())
  size = sum(layout.values())
  mirror_maps = mirror_lib.mirror_maps_of(probe)
  probe.close()
  frozen = composition.load_frozen_base(blind_path, layout, 12)
  agent = agent_lib.make_agent(config, size, 12, 0, mirror_maps, frozen)
  seeds = vector_env.environment_seeds(0, 0, config.num_envs)

  envs = vector_env.InProcessEnvironments(SHORT, seeds)
  environment_loop.EnvironmentLoop(envs, agent.actor).run(config.rollout_length, seeds)
  local = agent.actor.take_rollout()
  envs.close()

  spec = ray_collection.WorkerSpec(SHORT, config, size, 12, dict(layout), 0,
                                   mirror_maps if agent.learner.uses_mirror else None,
                                   (frozen.path, frozen.sha256))
  loop = ray_collection.RayEnvironmentLoop(agent, spec, seeds, num_workers=2)
  try:
    on_ray, pieces, _ = loop.collect(seeds)
  finally:
    loop.close()
  assert [p.steps for p in pieces] == [2 * 32, 32]  # blocks of 2 and 1 environments
  assert local.first.sum() >= 2 * config.num_envs  # episodes restarted inside
  # The exploration noise is the batch's, not drawn again per block.
  assert np.abs(local.action - local.mean).max() > 0.01
  _assert_rollouts_close(local, on_ray)


def _train(workdir, samples, blind, executor, resume=False):
  num_workers = 2 if executor == 'ray' else 0
  training.train(SHORT, 'visual_standard', config_lib.PPOConfig(**TINY), str(workdir), samples,
                 num_workers=num_workers, blind=blind, resume=resume, executor=executor,
                 **QUIET)
  state, _ = checkpoint.load(os.path.join(workdir, agents.CHECKPOINT_NAME))
  return state, loggers.read_csv(os.path.join(workdir, training.METRICS_NAME))


def test_two_iterations_agree_and_a_run_resumes_across_executors(tmp_path, blind_path,
                                                                 ray_instance):
  per_iteration = TINY['num_envs'] * TINY['rollout_length']
  local, local_rows = _train(tmp_path / 'local', 2 * per_iteration, blind_path, 'local')
  on_ray, ray_rows = _train(tmp_path / 'ray', 2 * per_iteration, blind_path, 'ray')
  _train(tmp_path / 'mixed', per_iteration, blind_path, 'local')
  mixed, mixed_rows = _train(tmp_path / 'mixed', 2 * per_iteration, blind_path, 'ray',
                             resume=True)
  assert [r['iteration'] for r in ray_rows] == [r['iteration'] for r in mixed_rows] == ['1', '2']
  for rows in (ray_rows, mixed_rows):
    for mine, theirs in zip(local_rows, rows):
      for field in ('episode_return', 'episode_length', 'episodes_ended', 'policy_loss'):
        np.testing.assert_allclose(float(mine[field]), float(theirs[field]), rtol=1e-3,
                                   atol=1e-5, err_msg=field)
  for name, value in local.items():
    if name.startswith('params/'):
      np.testing.assert_allclose(on_ray[name], value, atol=1e-4, err_msg=name)
      np.testing.assert_allclose(mixed[name], value, atol=1e-4, err_msg=name)
  assert local['iteration'] == on_ray['iteration'] == mixed['iteration'] == 2


def test_executor_arguments_are_checked(tmp_path):
  with pytest.raises(ValueError, match='executor must be'):
    training.train(SHORT, 'visual_standard', config_lib.PPOConfig(**TINY), str(tmp_path), 1,
                   executor='slurm', **QUIET)
  with pytest.raises(ValueError, match='goes with executor'):
    training.train(SHORT, 'visual_standard', config_lib.PPOConfig(**TINY), str(tmp_path), 1,
                   address='auto', **QUIET)
  assert not os.listdir(tmp_path)
