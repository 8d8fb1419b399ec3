"""Networks trained elsewhere, run as our own: torch LSTM weights and input adapters.

An imported network keeps its own inputs (the public framework's 44), so a
fixture of its source's inputs and outputs can be replayed exactly. An
`InputAdapter` says, by observation name, how each of those inputs is made
from a task's observation: a slice of a named observation, times a scale,
plus an offset. Every such adapter is affine, so building a controller
folds it into the network's first layer (`fold_adapter`): the result is an
ordinary actor of ours over the task's named observations, which the
residual's jitted acting step can run as a frozen base like any other.

torch's `nn.LSTM` orders its gates (i, f, g, o) and has two bias vectors;
Haiku's `hk.LSTM` orders them (i, g, f, o), has one bias and adds 1 to the
forget gate itself (`torch_lstm_to_haiku`).
"""

import collections
import dataclasses
from typing import Mapping, Sequence

import numpy as np

# torch's gate blocks, in the order Haiku wants them: (i, g, f, o).
_TORCH_TO_HAIKU_GATES = (0, 2, 1, 3)


def _reorder_gates(array: np.ndarray, hidden: int) -> np.ndarray:
  blocks = [array[k * hidden:(k + 1) * hidden] for k in range(4)]
  return np.concatenate([blocks[k] for k in _TORCH_TO_HAIKU_GATES], axis=0)


def torch_lstm_to_haiku(state: Mapping[str, np.ndarray], head: str,
                        head_name: str, prefix: str = 'lstm') -> dict:
  """Converts a torch `nn.LSTM` + `nn.Linear` head to our Haiku param tree.

  Args:
    state: the torch state dict as numpy arrays ('lstm.weight_ih_l0', ...).
    head: the torch head's name ('means' for the actor).
    head_name: our head's name ('mean' for the actor, 'value' for the critic).
    prefix: the torch LSTM's name.

  Returns:
    {'lstm_0/linear': {'w', 'b'}, ..., head_name: {'w', 'b'}}, float32:
    what `agents.ppo.networks` makes for hidden sizes of the same layers.
  """
  params, layer = {}, 0
  while f'{prefix}.weight_ih_l{layer}' in state:
    w_ih = np.asarray(state[f'{prefix}.weight_ih_l{layer}'], np.float64)
    w_hh = np.asarray(state[f'{prefix}.weight_hh_l{layer}'], np.float64)
    bias = (np.asarray(state[f'{prefix}.bias_ih_l{layer}'], np.float64)
            + np.asarray(state[f'{prefix}.bias_hh_l{layer}'], np.float64))
    hidden = w_hh.shape[1]
    if w_ih.shape[0] != 4 * hidden or w_hh.shape[0] != 4 * hidden:
      raise ValueError(f'{prefix} layer {layer}: weights of shape {w_ih.shape}, '
                       f'{w_hh.shape} are not an LSTM of {hidden} units')
    w = np.concatenate([w_ih, w_hh], axis=1)  # Haiku: Linear(concat[x, h]).
    bias = _reorder_gates(bias, hidden)
    bias[2 * hidden:3 * hidden] -= 1.0  # Haiku adds 1 to the forget gate.
    params[f'lstm_{layer}/linear'] = {
        'w': _reorder_gates(w, hidden).T.astype(np.float32),
        'b': bias.astype(np.float32)}
    layer += 1
  if not layer:
    raise ValueError(f'no {prefix}.weight_ih_l0 in the state dict: not an LSTM')
  params[head_name] = {
      'w': np.asarray(state[f'{head}.weight'], np.float32).T.copy(),
      'b': np.asarray(state[f'{head}.bias'], np.float32).copy()}
  return params


@dataclasses.dataclass(frozen=True)
class Piece:
  """Inputs `scale * observation[name][start:stop] + offset` of an adapter."""
  observation: str
  start: int
  stop: int
  scale: float = 1.0
  offset: float = 0.0

  @property
  def size(self) -> int:
    return self.stop - self.start


@dataclasses.dataclass(frozen=True)
class InputAdapter:
  """How an imported network's inputs are made from named observations."""
  pieces: tuple

  @property
  def input_size(self) -> int:
    return sum(p.size for p in self.pieces)

  @property
  def observation_names(self) -> list:
    return list(dict.fromkeys(p.observation for p in self.pieces))

  @classmethod
  def from_dict(cls, spec: Mapping) -> 'InputAdapter':
    try:
      pieces = tuple(
          Piece(str(p['observation']), int(p['start']), int(p['stop']),
                float(p.get('scale', 1.0)), float(p.get('offset', 0.0)))
          for p in spec['inputs'])
    except (KeyError, TypeError, ValueError) as error:
      raise ValueError(f'adapter: each input needs observation, start, stop '
                       f'(and optionally scale, offset): {error!r}') from None
    for p in pieces:
      if not 0 <= p.start < p.stop:
        raise ValueError(f'adapter: empty or negative slice {p}')
    if not pieces:
      raise ValueError('adapter: no inputs')
    return cls(pieces)

  def to_dict(self) -> dict:
    return {'inputs': [dataclasses.asdict(p) for p in self.pieces]}

  def affine(self, layout: Sequence) -> tuple:
    """(A [inputs, D], b [inputs]): the adapter on a flat observation of
    `layout` ((name, size) pairs in order) is A @ x + b.

    Raises ValueError naming a piece the layout cannot give.
    """
    offsets, start = {}, 0
    for name, size in layout:
      offsets[name] = (start, int(size))
      start += int(size)
    matrix = np.zeros((self.input_size, start))
    bias = np.zeros(self.input_size)
    row = 0
    for p in self.pieces:
      if p.observation not in offsets or p.stop > offsets[p.observation][1]:
        raise ValueError(
            f'adapter input {p} needs {p.observation!r} with at least {p.stop} '
            f'values; the observation is {[tuple(x) for x in layout]}')
      base = offsets[p.observation][0]
      for k in range(p.size):
        matrix[row + k, base + p.start + k] = p.scale
      bias[row:row + p.size] = p.offset
      row += p.size
    return matrix, bias

  def apply(self, observation: Mapping) -> np.ndarray:
    """The network's inputs from a dict observation (for checks and tests)."""
    return np.concatenate([
        p.scale * np.asarray(observation[p.observation], np.float64)[p.start:p.stop]
        + p.offset for p in self.pieces])


def fold_adapter(actor_params: Mapping, matrix: np.ndarray, bias: np.ndarray,
                 action_offset=None) -> dict:
  """The actor params that compute `network(A @ x + b) + action_offset`.

  The first LSTM layer's input weights w (rows: inputs, then hidden) become
  (A^T w_inputs, w_hidden) and its bias gains b @ w_inputs; the offset goes
  into the head's bias. Exact up to float32 rounding.
  """
  params = {k: dict(v) for k, v in actor_params.items()}
  first = params['lstm_0/linear']
  w = np.asarray(first['w'], np.float64)
  inputs = matrix.shape[0]
  w_in, w_hidden = w[:inputs], w[inputs:]
  if w_hidden.shape[0] * 4 != w.shape[1]:
    raise ValueError(f'the network takes {w.shape[0] - w.shape[1] // 4} inputs, '
                     f'the adapter makes {inputs}')
  first['w'] = np.concatenate([matrix.T @ w_in, w_hidden]).astype(np.float32)
  first['b'] = (np.asarray(first['b'], np.float64) + bias @ w_in).astype(np.float32)
  if action_offset is not None:
    head = next(k for k in params if not k.startswith('lstm_'))
    params[head]['b'] = (np.asarray(params[head]['b'], np.float64)
                         + np.asarray(action_offset, np.float64)).astype(np.float32)
  return params


def layout_of(names_and_sizes) -> collections.OrderedDict:
  return collections.OrderedDict((n, int(s)) for n, s in names_and_sizes)
