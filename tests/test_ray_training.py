"""agents.train on Ray: the first batch is the in-process one to float32
rounding, two iterations agree with the in-process run, and a run started
in local worker processes resumes on Ray (a local Ray of 2 CPUs, a tiny
residual on a one-iteration blind base)."""

import os

import numpy as np
import pytest

import agents
from agents.controllers import checkpoint
from agents.training import loggers
from agents.training import rollout_workers
from agents.training import trainer
from agents.ppo import config as config_lib

from rollout_helpers import (QUIET, SHORT, TINY, assert_first_batch_matches,  # pylint: disable=unused-import
                             blind_path)


@pytest.mark.slow
def test_the_first_batch_on_ray_is_the_in_process_one(blind_path, ray_instance):
  assert_first_batch_matches(
      blind_path,
      lambda spec, seeds: rollout_workers.RolloutPool(spec, seeds, num_workers=2, executor_name='ray'))


def _train(workdir, samples, blind, executor, resume=False, num_workers=2):
  trainer.train(SHORT, 'visual_standard', config_lib.PPOConfig(**TINY), str(workdir), samples,
                 num_workers=num_workers, blind=blind, resume=resume, executor=executor,
                 **QUIET)
  state, _ = checkpoint.load(os.path.join(workdir, agents.CHECKPOINT_NAME))
  return state, loggers.read_csv(os.path.join(workdir, trainer.METRICS_NAME))


@pytest.mark.slow
def test_two_iterations_agree_and_a_run_resumes_across_executors(tmp_path, blind_path,
                                                                 ray_instance):
  per_iteration = TINY['num_envs'] * TINY['rollout_length']
  # The reference: every environment and the actor in this process.
  local, local_rows = _train(tmp_path / 'local', 2 * per_iteration, blind_path, 'local',
                             num_workers=0)
  # One iteration in local worker processes, the second on Ray. (A fresh
  # start on Ray is the first-batch test above: the same batch, the same
  # learner, so a whole fresh run on Ray would repeat it.)
  _train(tmp_path / 'mixed', per_iteration, blind_path, 'local')
  mixed, mixed_rows = _train(tmp_path / 'mixed', 2 * per_iteration, blind_path, 'ray',
                             resume=True)
  assert [r['iteration'] for r in mixed_rows] == ['1', '2']
  for mine, theirs in zip(local_rows, mixed_rows):
    for field in ('episode_return', 'episode_length', 'episodes_ended', 'policy_loss'):
      np.testing.assert_allclose(float(mine[field]), float(theirs[field]), rtol=1e-3,
                                 atol=1e-5, err_msg=field)
  for name, value in local.items():
    if name.startswith('params/'):
      np.testing.assert_allclose(mixed[name], value, atol=1e-4, err_msg=name)
  assert local['iteration'] == mixed['iteration'] == 2


def test_executor_arguments_are_checked(tmp_path):
  with pytest.raises(ValueError, match='executor must be'):
    trainer.train(SHORT, 'visual_standard', config_lib.PPOConfig(**TINY), str(tmp_path), 1,
                   executor='slurm', **QUIET)
  with pytest.raises(ValueError, match='goes with executor'):
    trainer.train(SHORT, 'visual_standard', config_lib.PPOConfig(**TINY), str(tmp_path), 1,
                   address='auto', **QUIET)
  assert not os.listdir(tmp_path)
