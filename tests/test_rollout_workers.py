"""Rollout workers in local processes: the batch they collect is the one
an in-process actor collects, and their failures are clear."""

import numpy as np
import pytest

import agents
from agents.controllers import checkpoint
from agents.controllers import residual
from agents.training import rollout_workers
from agents.training import trainer

from rollout_helpers import assert_first_batch_matches, blind_path, in_process_batch  # pylint: disable=unused-import


@pytest.mark.slow
def test_the_first_batch_in_worker_processes_is_the_in_process_one(blind_path):
  assert_first_batch_matches(
      blind_path, lambda spec, seeds: rollout_workers.RolloutPool(spec, seeds, num_workers=2))


@pytest.mark.slow
def test_workers_give_the_residual_its_command_offset(blind_path):
  offset = residual.CommandOffset(limit=0.4)
  assert_first_batch_matches(
      blind_path, lambda spec, seeds: rollout_workers.RolloutPool(spec, seeds, num_workers=2),
      offset)
  # (Workers that dropped the offset would step their environments
  # differently: the observations would not match the in-process batch.)
  batch, _, _, _ = in_process_batch(blind_path, offset)
  assert batch.action.shape[-1] == 13


@pytest.mark.slow
def test_a_worker_that_cannot_start_says_why(blind_path):
  _, _, spec, seeds = in_process_batch(blind_path)
  wrong = spec._replace(blind=(spec.blind[0], '0' * 64))
  with pytest.raises(RuntimeError, match=r'(?s)rollout worker 0 failed.*has sha256'):
    rollout_workers.RolloutPool(wrong, seeds, num_workers=1)


def _train_point_mass(workdir, num_workers):
  import toy_envs  # pylint: disable=import-outside-toplevel
  config = toy_envs.tiny_config(num_envs=4, rollout_length=32, sequence_length=16)
  trainer.train(toy_envs.PointMass, 'point_mass', config, str(workdir), 2 * 4 * 32, seed=1,
                 num_workers=num_workers, eval_episodes=0, show_progress=False,
                 log=lambda _: None)
  state, _ = checkpoint.load(str(workdir / agents.CHECKPOINT_NAME))
  return state


@pytest.mark.slow
def test_a_worker_count_reproduces_its_run_exactly(tmp_path):
  first = _train_point_mass(tmp_path / 'a', 2)
  again = _train_point_mass(tmp_path / 'b', 2)
  in_process = _train_point_mass(tmp_path / 'c', 0)
  for name, value in first.items():
    np.testing.assert_array_equal(value, again[name], err_msg=name)
    if name.startswith('params/'):
      np.testing.assert_allclose(value, in_process[name], atol=1e-5, err_msg=name)
