"""Cutting rollouts into training sequences: chunks and episodes."""

import numpy as np
import pytest

from agents.ppo import rollout as rollout_lib


def make_rollout(steps=8, envs=2, chunk=4, firsts=((0, 0), (0, 1), (5, 0))):
  first = np.zeros((steps, envs), bool)
  for t, e in firsts:
    first[t, e] = True
  last = np.zeros((steps, envs), bool)
  for t, e in firsts:
    if t > 0:
      last[t - 1, e] = True
  # Encode (t, env) in the observation so positions can be checked.
  obs = np.array([[[t, e] for e in range(envs)] for t in range(steps)],
                 np.float32)
  states = {'actor': np.arange(steps // chunk * envs, dtype=np.float32).reshape(
      steps // chunk, envs, 1)}
  zeros = np.zeros((steps, envs), np.float32)
  return rollout_lib.Rollout(
      observation=obs, first=first, last=last, action=obs[..., :1],
      mean=obs[..., :1], log_std=obs[..., :1], log_prob=zeros,
      value=np.zeros((steps + 1, envs), np.float32), reward=zeros,
      discount=zeros + 1, chunk_states=states)


def test_chunks_are_consecutive_windows_with_their_stored_states():
  rollout = make_rollout()
  advantage = rollout.observation[..., 0] * 10 + rollout.observation[..., 1]
  batch = rollout_lib.cut_chunks(rollout, advantage, advantage, 4)
  assert batch.observation.shape == (4, 4, 2)
  for row in range(4):
    chunk, env = divmod(row, 2)
    np.testing.assert_array_equal(batch.observation[row, :, 0],
                                  np.arange(4) + 4 * chunk)
    np.testing.assert_array_equal(batch.observation[row, :, 1], env)
    assert batch.initial_state['actor'][row, 0] == chunk * 2 + env
  # Advantage is t * 10 + env.
  np.testing.assert_array_equal(batch.advantage[2], [40, 50, 60, 70])
  # The auto-reset slot (t = 4 of env 0, LAST) is masked out.
  assert not batch.mask[2, 0] and batch.mask[2, 1:].all()


def test_chunks_need_a_dividing_length_and_stored_states():
  rollout = make_rollout()
  with pytest.raises(ValueError, match='does not divide'):
    rollout_lib.cut_chunks(rollout, rollout.reward, rollout.reward, 3)
  with pytest.raises(ValueError, match='states'):
    rollout_lib.cut_chunks(rollout._replace(chunk_states=None), rollout.reward,
                           rollout.reward, 4)


def test_episodes_are_padded_zero_state_sequences():
  rollout = make_rollout()
  zero_state = lambda n: {'actor': np.zeros((n, 1), np.float32)}
  batch = rollout_lib.cut_episodes(rollout, rollout.reward, rollout.reward,
                                   length=8, multiple=2, zero_state=zero_state)
  # Pieces: env 0 [0, 5) and [5, 8); env 1 [0, 8). Three, rounded up to four.
  assert batch.observation.shape == (4, 8, 2)
  np.testing.assert_array_equal(batch.observation[0, :5, 0], np.arange(5))
  np.testing.assert_array_equal(batch.observation[1, :3, 0], [5, 6, 7])
  np.testing.assert_array_equal(batch.mask.sum(axis=1), [4, 3, 8, 0])
  assert batch.first[:, 0].all()
  np.testing.assert_array_equal(batch.initial_state['actor'], 0.0)


def test_episode_longer_than_sequence_is_refused():
  rollout = make_rollout()
  with pytest.raises(ValueError, match='exceeds sequence_length'):
    rollout_lib.cut_episodes(rollout, rollout.reward, rollout.reward, length=6,
                             multiple=1, zero_state=lambda n: {})
