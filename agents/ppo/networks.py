"""Haiku networks: a recurrent Gaussian actor and a recurrent critic.

Both take time-major sequences `[T, B, D]` with `first` flags `[T, B]`: where
`first` is set (an episode's first step) the recurrent state is zeroed before
the step, so one unroll may run across several episodes. Acting uses the same
function with T = 1, so training and acting cannot drift apart.

Actor and critic are separate transforms with separate parameters (as in the
public framework). An asymmetric critic reads privileged values the actor
does not: they end the input vector, and the actor reads only its prefix. The actor of a residual controller is an ordinary actor
whose output is added to a frozen controller's (`agents.controllers.residual`); only its
last layer starts differently, near zero (`residual_init_std`).
"""

import dataclasses
from typing import Any, Callable, Sequence

import haiku as hk
import jax
import jax.numpy as jnp
import numpy as np

from agents.ppo import config as config_lib

RecurrentState = Any


class FeedForwardCore(hk.RNNCore):
  """An MLP dressed as a recurrent core with a dummy state.

  It lets the feed-forward baseline go through exactly the same unroll,
  rollout and loss code as the LSTM.
  """

  def __init__(self, hidden_sizes: Sequence[int], name=None):
    super().__init__(name=name)
    self._mlp = hk.nets.MLP(list(hidden_sizes), activation=jax.nn.relu,
                            activate_final=True)

  def __call__(self, inputs, state):
    return self._mlp(inputs), state

  def initial_state(self, batch_size):
    shape = (1,) if batch_size is None else (batch_size, 1)
    return jnp.zeros(shape, jnp.float32)


def make_core(kind: str, hidden_sizes: Sequence[int]) -> hk.RNNCore:
  """Stacked LSTM layers ('lstm'; the gates are the nonlinearity) or an MLP."""
  if kind == 'lstm':
    return hk.DeepRNN([hk.LSTM(size, name=f'lstm_{i}')
                       for i, size in enumerate(hidden_sizes)])
  if kind == 'mlp':
    return FeedForwardCore(hidden_sizes, name='mlp')
  raise ValueError(f"unknown core {kind!r}; expected 'lstm' or 'mlp'")


class _GateWeights(hk.Module):
  """The weights `hk.LSTM` keeps under `<layer>/linear`: w [in + H, 4H], b."""

  def __call__(self, fan_in: int, width: int):
    w = hk.get_parameter('w', (fan_in, width), init=(
        hk.initializers.TruncatedNormal(1.0 / np.sqrt(fan_in))))
    b = hk.get_parameter('b', (width,), init=jnp.zeros)
    return w, b


class _LSTMLayer(hk.Module):
  """One `hk.LSTM` layer unrolled over a whole sequence at once.

  The same parameters, gates and state as `hk.LSTM` inside `hk.ResetCore`,
  but the input's share of the gates (x W_x + b) is one matrix product over
  all T x B rows before the scan, and only the recurrent share (h W_h) stays
  inside it. The height map makes the input ten times wider than the state,
  so this takes most of the work, forward and backward, out of T small
  products.
  """

  def __init__(self, hidden_size: int, name: str):
    super().__init__(name=name)
    self._hidden_size = hidden_size

  def __call__(self, inputs, first, state: hk.LSTMState):
    input_size = inputs.shape[-1]
    w, b = _GateWeights(name='linear')(input_size + self._hidden_size,
                                       4 * self._hidden_size)
    input_gates = jnp.einsum('tbd,dg->tbg', inputs, w[:input_size]) + b
    w_hidden = w[input_size:]

    def step(carry, xs):
      hidden, cell = carry
      gates, reset = xs
      keep = jnp.logical_not(reset)[:, None].astype(hidden.dtype)
      hidden, cell = hidden * keep, cell * keep
      i, g, f, o = jnp.split(gates + hidden @ w_hidden, 4, axis=-1)
      # hk.LSTM's gate order (i, g, f, o) and its forget-gate bias of 1.
      cell = jax.nn.sigmoid(f + 1.0) * cell + jax.nn.sigmoid(i) * jnp.tanh(g)
      hidden = jax.nn.sigmoid(o) * jnp.tanh(cell)
      return (hidden, cell), hidden

    (hidden, cell), outputs = jax.lax.scan(
        step, (state.hidden, state.cell), (input_gates, first))
    return outputs, hk.LSTMState(hidden=hidden, cell=cell)


def unroll(kind: str, hidden_sizes: Sequence[int], inputs, first, state):
  """Runs the core over `[T, B, D]` inputs, zeroing the state where `first`.

  Sequences (the learner's, T > 1) of the LSTM stack are unrolled layer by
  layer (`_LSTMLayer`), with the parameters and state of `make_core('lstm',
  ...)` and its outputs to float32 rounding. A single step (acting, T = 1)
  goes through `hk.LSTM` itself, so controllers act bit for bit as they did
  when their results were recorded.
  """
  if kind == 'lstm' and inputs.shape[0] > 1:
    outputs, new_state = inputs, []
    for i, (size, layer_state) in enumerate(zip(hidden_sizes, state)):
      outputs, layer_state = _LSTMLayer(size, name=f'lstm_{i}')(
          outputs, first, layer_state)
      new_state.append(layer_state)
    return outputs, tuple(new_state)
  return stepwise_unroll(kind, hidden_sizes, inputs, first, state)


def stepwise_unroll(kind: str, hidden_sizes: Sequence[int], inputs, first, state):
  """`make_core(kind, ...)` stepped by `hk.dynamic_unroll` under `hk.ResetCore`:
  what `unroll` does for a single step, and the reference its layer-wise
  sequences are tested and benchmarked against."""
  core = make_core(kind, hidden_sizes)
  return hk.dynamic_unroll(hk.ResetCore(core), (inputs, first), state)


def _actor_fn(inputs, first, state, *, action_size, config, residual):
  features, state = unroll(config.core, config.hidden_sizes, inputs, first,
                           state)
  # A small last layer starts the policy near zero offsets, i.e. near the
  # walker's standing PD targets, instead of at large random targets. A
  # residual's is smaller still, so the composition starts near its base,
  # but not exactly zero: with a zero head the LSTM layers below it get
  # exactly zero gradient and learn only once a random-walking head moves.
  if residual:
    w_init = (jnp.zeros if config.residual_init_std == 0 else
              hk.initializers.TruncatedNormal(config.residual_init_std))
  else:
    w_init = hk.initializers.VarianceScaling(0.01)
  mean = hk.Linear(action_size, w_init=w_init, name='mean')(features)
  initial_log_std = initial_log_stds(config, action_size)
  if config.learn_std:
    log_std = hk.get_parameter(
        'log_std', (action_size,),
        init=lambda shape, dtype: jnp.asarray(initial_log_std, dtype))
    log_std = jnp.clip(log_std, config.min_log_std, config.max_log_std)
  else:
    log_std = jnp.asarray(initial_log_std, jnp.float32)
  return mean, jnp.broadcast_to(log_std, mean.shape), state


def initial_log_stds(config: config_lib.PPOConfig, action_size: int) -> np.ndarray:
  """log(init_std x std_scales) per action dimension (all 1 if none given)."""
  scales = np.ones(action_size) if not config.std_scales else np.asarray(
      config.std_scales, float)
  if scales.shape != (action_size,):
    raise ValueError(f'std_scales has {scales.size} entries for {action_size} '
                     'action dimensions')
  return np.log(config.init_std * scales).astype(np.float32)


def _critic_fn(inputs, first, state, *, config):
  features, state = unroll(config.core, config.critic_hidden_sizes, inputs,
                           first, state)
  value = hk.Linear(1, name='value')(features) * config.value_scale
  return jnp.squeeze(value, axis=-1), state


@dataclasses.dataclass(frozen=True)
class PPONetworks:
  """Pure functions of the actor and critic.

  Attributes:
    observation_size: length of the actor's flat observation.
    action_size: length of the action.
    actor_apply: (params, obs [T,B,D], first [T,B], state) ->
      (mean [T,B,A], log_std [T,B,A], state).
    critic_apply: (params, obs, first, state) -> (value [T,B], state).
    actor_initial_state: batch_size -> zero actor state.
    critic_initial_state: batch_size -> zero critic state.
    init: key -> {'actor': params, 'critic': params}.
    privileged_size: values after the actor's that only the critic reads.
      Both functions take inputs of `input_size`; the actor drops them.
  """
  observation_size: int
  action_size: int
  actor_apply: Callable[..., Any]
  critic_apply: Callable[..., Any]
  actor_initial_state: Callable[[int], RecurrentState]
  critic_initial_state: Callable[[int], RecurrentState]
  init: Callable[[jax.Array], dict]
  privileged_size: int = 0

  @property
  def input_size(self) -> int:
    """Length of the vector both functions take: the actor's, then the
    critic's privileged values."""
    return self.observation_size + self.privileged_size


def _zero_state_fn(kind, hidden_sizes):
  transformed = hk.without_apply_rng(hk.transform(
      lambda batch: make_core(kind, hidden_sizes).initial_state(batch)))
  return lambda batch_size: transformed.apply({}, batch_size)


def make_networks(observation_size: int, action_size: int,
                  config: config_lib.PPOConfig,
                  residual: bool = False, privileged_size: int = 0) -> PPONetworks:
  """Builds the actor and critic described by `config`.

  Args:
    observation_size: length of the flat observation.
    action_size: length of the action.
    config: the layer sizes and the Gaussian's settings.
    residual: the actor's output is added to a frozen controller's; its last
      layer's weights are then drawn with std `config.residual_init_std`
      (only `init` differs, so a checkpoint loads the same either way).
    privileged_size: values after the observation that only the critic
      reads (an asymmetric critic); the actor's parameters do not depend on it.
  """
  if privileged_size < 0:
    raise ValueError(f'privileged_size must be >= 0, got {privileged_size}')
  actor = hk.without_apply_rng(hk.transform(
      lambda o, f, s: _actor_fn(o, f, s, action_size=action_size,
                                config=config, residual=residual)))
  critic = hk.without_apply_rng(hk.transform(
      lambda o, f, s: _critic_fn(o, f, s, config=config)))
  actor_initial_state = _zero_state_fn(config.core, config.hidden_sizes)
  critic_initial_state = _zero_state_fn(config.core, config.critic_hidden_sizes)

  def actor_apply(params, inputs, first, state):
    return actor.apply(params, inputs[..., :observation_size], first, state)

  def init(key):
    actor_key, critic_key = jax.random.split(key)
    inputs = jnp.zeros((1, 1, observation_size + privileged_size), jnp.float32)
    first = jnp.ones((1, 1), bool)
    return {
        'actor': actor.init(actor_key, inputs[..., :observation_size], first,
                            actor_initial_state(1)),
        'critic': critic.init(critic_key, inputs, first, critic_initial_state(1)),
    }

  return PPONetworks(
      observation_size=observation_size, action_size=action_size,
      actor_apply=actor_apply if privileged_size else actor.apply,
      critic_apply=critic.apply, actor_initial_state=actor_initial_state,
      critic_initial_state=critic_initial_state, init=init,
      privileged_size=privileged_size)
