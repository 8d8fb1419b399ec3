"""Rollouts as collected, and their cut into training sequences.

A rollout is time-major `[T, N]`: T control steps of N environments, all
started from fresh episodes. Training needs sequences `[B, L]` with the
recurrent state each one starts from; there are two ways to cut them:

  chunks:   windows of L consecutive steps running across episode boundaries
            (the `first` flags reset the LSTM inside), starting from the LSTM
            states the actor stored while acting. No padding.
  episodes: one sequence per episode from a zero state, padded to L with a
            zero mask. The number of sequences varies, so it is rounded up to
            a few fixed sizes to bound recompilation.
"""

from typing import Any, NamedTuple, Optional

import jax
import numpy as np


class Rollout(NamedTuple):
  """What the actor recorded; see `losses.gae_inputs` for the conventions.

  Attributes:
    observation: [T, N, D] raw flat observation of ts_t.
    first: [T, N] ts_t starts an episode (the LSTM state is zeroed).
    last: [T, N] ts_t ends an episode (step t is an auto-reset slot).
    action: [T, N, A] sampled action.
    mean: [T, N, A] policy mean at collection.
    log_std: [T, N, A] policy log-std at collection.
    log_prob: [T, N] log-probability of the action at collection.
    value: [T + 1, N] critic value of ts_0..ts_T.
    reward: [T, N] reward of ts_{t+1}.
    discount: [T, N] discount of ts_{t+1}.
    chunk_states: recurrent states stored every L steps, leaves [T // L, N,
      ...] ({'actor', 'critic', 'mirror'}), or None.
  """
  observation: np.ndarray
  first: np.ndarray
  last: np.ndarray
  action: np.ndarray
  mean: np.ndarray
  log_std: np.ndarray
  log_prob: np.ndarray
  value: np.ndarray
  reward: np.ndarray
  discount: np.ndarray
  chunk_states: Optional[Any]


class Batch(NamedTuple):
  """Training sequences, sequence-major `[B, L, ...]`."""
  observation: Any
  first: Any
  action: Any
  mean: Any
  log_std: Any
  log_prob: Any
  advantage: Any
  target: Any
  mask: Any
  initial_state: Any


_STEP_FIELDS = ('observation', 'first', 'action', 'mean', 'log_std', 'log_prob')


def cut_chunks(rollout: Rollout, advantage, target, length: int) -> Batch:
  """Cuts `[T, N]` into `[(T // L) * N, L]` windows (row = chunk * N + env)."""
  steps, num_envs = rollout.first.shape
  if steps % length:
    raise ValueError(f'sequence length {length} does not divide {steps} steps')
  if rollout.chunk_states is None:
    raise ValueError('chunked training needs the states stored while acting')

  def window(x):
    x = np.asarray(x)
    x = x.reshape((steps // length, length, num_envs) + x.shape[2:])
    x = np.swapaxes(x, 1, 2)
    return x.reshape((-1, length) + x.shape[3:])

  fields = {name: window(getattr(rollout, name)) for name in _STEP_FIELDS}
  initial_state = jax.tree.map(
      lambda s: np.asarray(s).reshape((-1,) + np.shape(s)[2:]),
      rollout.chunk_states)
  return Batch(advantage=window(advantage), target=window(target),
               mask=window(~rollout.last), initial_state=initial_state,
               **fields)


def _bucket(count: int, multiple: int) -> int:
  """Rounds up to `multiple` times a power of two (few distinct shapes)."""
  per = -(-count // multiple)
  return multiple * (1 << max(per - 1, 0).bit_length())


def cut_episodes(rollout: Rollout, advantage, target, length: int,
                 multiple: int, zero_state) -> Batch:
  """One zero-state sequence per episode, padded to `length`.

  Args:
    rollout: the collected rollout (it starts with fresh episodes).
    advantage: [T, N] advantages.
    target: [T, N] value targets.
    length: padded sequence length; must exceed every episode piece.
    multiple: the number of sequences is padded to a multiple of this (the
      number of minibatches) times a power of two.
    zero_state: batch_size -> zero recurrent state tree.
  """
  steps, num_envs = rollout.first.shape
  pieces = []  # (env, start, stop)
  for env in range(num_envs):
    starts = np.flatnonzero(rollout.first[:, env])
    if not starts.size or starts[0] != 0:
      starts = np.concatenate([[0], starts])
    stops = np.concatenate([starts[1:], [steps]])
    pieces.extend((env, a, b) for a, b in zip(starts, stops))
  longest = max(b - a for _, a, b in pieces)
  if longest > length:
    raise ValueError(
        f'an episode piece of {longest} steps exceeds sequence_length '
        f'{length}; in episodes mode sequence_length must exceed the longest '
        'episode (time limit in control steps + 1)')
  num_sequences = _bucket(len(pieces), multiple)
  time_index = np.zeros((num_sequences, length), np.int64)
  env_index = np.zeros((num_sequences, length), np.int64)
  valid = np.zeros((num_sequences, length), bool)
  for row, (env, a, b) in enumerate(pieces):
    time_index[row, :b - a] = np.arange(a, b)
    env_index[row, :] = env
    valid[row, :b - a] = True

  def gather(x):
    x = np.asarray(x)[time_index, env_index]
    pad = valid.reshape(valid.shape + (1,) * (x.ndim - 2))
    return np.where(pad, x, np.zeros_like(x))

  fields = {name: gather(getattr(rollout, name)) for name in _STEP_FIELDS}
  # Padding starts a fresh (ignored) episode, so no state crosses into it.
  fields['first'] = np.where(valid, fields['first'], True)
  mask = valid & ~gather(rollout.last)
  return Batch(advantage=gather(advantage), target=gather(target), mask=mask,
               initial_state=jax.tree.map(np.asarray,
                                          zero_state(num_sequences)),
               **fields)
