"""Actor and critic: reset masking, shapes, sizes, fixed and learned std."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from agents.ppo import networks
from agents.ppo import config as config_lib


def make(**overrides):
  config = config_lib.PPOConfig(**dict(
      dict(hidden_sizes=(8, 8), critic_hidden_sizes=(8,)), **overrides))
  nets = networks.make_networks(5, 3, config)
  return nets, nets.init(jax.random.PRNGKey(0))


def random_state(state, seed):
  leaves, treedef = jax.tree.flatten(state)
  keys = jax.random.split(jax.random.PRNGKey(seed), len(leaves))
  return jax.tree.unflatten(
      treedef, [jax.random.normal(k, l.shape) for k, l in zip(keys, leaves)])


@pytest.mark.slow
def test_reset_flag_zeroes_the_state_inside_an_unroll():
  nets, params = make()
  obs = jax.random.normal(jax.random.PRNGKey(1), (6, 2, 5))
  first = np.zeros((6, 2), bool)
  first[3, 0] = True  # Env 0 starts a new episode at t = 3.
  state = random_state(nets.actor_initial_state(2), 2)
  mean, _, _ = nets.actor_apply(params['actor'], obs, first, state)

  # Env 0 from t = 3 on equals a fresh unroll of its tail from a zero state.
  tail, _, _ = nets.actor_apply(params['actor'], obs[3:, :1],
                                np.zeros((3, 1), bool),
                                nets.actor_initial_state(1))
  np.testing.assert_allclose(mean[3:, 0], tail[:, 0], rtol=1e-5, atol=1e-6)
  # Env 1 never resets: its outputs depend on the carried state throughout.
  zero_start, _, _ = nets.actor_apply(params['actor'], obs[:, 1:],
                                      np.zeros((6, 1), bool),
                                      nets.actor_initial_state(1))
  assert not np.allclose(mean[:, 1], zero_start[:, 0])


@pytest.mark.slow
def test_reset_at_start_ignores_the_given_state_for_actor_and_critic():
  nets, params = make()
  obs = jax.random.normal(jax.random.PRNGKey(3), (4, 1, 5))
  first = np.array([[True], [False], [False], [False]])
  for apply, zero in ((nets.actor_apply, nets.actor_initial_state),
                      (nets.critic_apply, nets.critic_initial_state)):
    name = 'actor' if apply is nets.actor_apply else 'critic'
    out_random = apply(params[name], obs, first, random_state(zero(1), 4))[0]
    out_zero = apply(params[name], obs, first, zero(1))[0]
    np.testing.assert_allclose(out_random, out_zero, rtol=1e-6)


@pytest.mark.slow
def test_unroll_equals_step_by_step():
  nets, params = make()
  obs = jax.random.normal(jax.random.PRNGKey(5), (5, 3, 5))
  first = np.zeros((5, 3), bool)
  first[0] = True
  first[2, 1] = True
  whole, _, _ = nets.actor_apply(params['actor'], obs, first,
                                 nets.actor_initial_state(3))
  state = nets.actor_initial_state(3)
  for t in range(5):
    step, _, state = nets.actor_apply(params['actor'], obs[t:t + 1],
                                      first[t:t + 1], state)
    np.testing.assert_allclose(step[0], whole[t], rtol=1e-5, atol=1e-6)


def test_default_sizes_match_the_public_framework():
  config = config_lib.PPOConfig()
  nets = networks.make_networks(44, 10, config)
  params = jax.eval_shape(nets.init, jax.random.PRNGKey(0))  # No compile.
  count = lambda tree: sum(x.size for x in jax.tree.leaves(tree))
  # PyTorch's LSTM has two bias vectors per layer (512 more for 2 x 64).
  assert count(params['actor']) == 62090 - 512
  assert count(params['critic']) == 61505 - 512


def test_fixed_std_and_learned_std():
  nets, params = make()
  obs = jnp.zeros((1, 1, 5))
  first = jnp.ones((1, 1), bool)
  _, log_std, _ = nets.actor_apply(params['actor'], obs, first,
                                   nets.actor_initial_state(1))
  np.testing.assert_allclose(np.exp(log_std), 0.13, rtol=1e-6)
  assert 'log_std' not in str(jax.tree_util.tree_structure(params['actor']))

  nets, params = make(learn_std=True, init_std=0.5, max_log_std=-1.0)
  leaves = jax.tree_util.tree_flatten_with_path(params['actor'])[0]
  assert any('log_std' in jax.tree_util.keystr(p) for p, _ in leaves)
  _, log_std, _ = nets.actor_apply(params['actor'], obs, first,
                                   nets.actor_initial_state(1))
  # log(0.5) is clamped to the upper bound.
  np.testing.assert_allclose(log_std, -1.0)


@pytest.mark.slow
def test_feed_forward_core_has_no_memory():
  nets, params = make(core='mlp')
  obs = jax.random.normal(jax.random.PRNGKey(7), (4, 1, 5))
  obs = obs.at[2].set(obs[0])  # Same input at t = 0 and t = 2.
  mean, _, _ = nets.actor_apply(params['actor'], obs, np.zeros((4, 1), bool),
                                nets.actor_initial_state(1))
  np.testing.assert_allclose(mean[0], mean[2], rtol=1e-6)


def test_unknown_core_is_refused():
  with pytest.raises(ValueError, match='unknown core'):
    make(core='gru')


def _haiku_lstm_unroll(hidden_sizes):
  """The reference: `hk.LSTM` layers in `hk.DeepRNN`, under `hk.ResetCore`."""
  import haiku as hk
  return hk.without_apply_rng(hk.transform(
      lambda x, f, s: networks.stepwise_unroll('lstm', hidden_sizes, x, f, s)))


def _layerwise_unroll(hidden_sizes):
  import haiku as hk
  return hk.without_apply_rng(hk.transform(
      lambda x, f, s: networks.unroll('lstm', hidden_sizes, x, f, s)))


@pytest.mark.slow
def test_layerwise_lstm_has_hk_lstm_parameters_and_outputs():
  sizes = (6, 4)
  reference, layerwise = _haiku_lstm_unroll(sizes), _layerwise_unroll(sizes)
  zero = networks._zero_state_fn('lstm', sizes)
  obs = jax.random.normal(jax.random.PRNGKey(7), (7, 3, 9))
  first = np.zeros((7, 3), bool)
  first[0, 0] = first[4, 1] = first[2, 2] = True
  # Same names, shapes and initial values from the same key: checkpoints of
  # either load in the other, and a fresh run starts where it always did.
  key = jax.random.PRNGKey(11)
  ref_params = reference.init(key, obs[:1], first[:1], zero(3))
  params = layerwise.init(key, obs[:1], first[:1], zero(3))
  assert jax.tree.structure(params) == jax.tree.structure(ref_params)
  for a, b in zip(jax.tree.leaves(params), jax.tree.leaves(ref_params)):
    np.testing.assert_array_equal(a, b)
  # Same outputs and final state from a carried (non-zero) state with
  # resets in mid-sequence; biases made non-zero so they are exercised.
  params = jax.tree.map(lambda p: p + 0.1, params)
  state = random_state(zero(3), 12)
  ref_out, ref_state = reference.apply(params, obs, first, state)
  out, new_state = layerwise.apply(params, obs, first, state)
  np.testing.assert_allclose(out, ref_out, rtol=1e-5, atol=1e-6)
  for a, b in zip(jax.tree.leaves(new_state), jax.tree.leaves(ref_state)):
    np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
  # The gradients the learner takes agree as well.
  grad = jax.grad(lambda p, t: jnp.sum(t.apply(p, obs, first, state)[0] ** 2))
  for a, b in zip(jax.tree.leaves(grad(params, layerwise)),
                  jax.tree.leaves(grad(params, reference))):
    np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-5)
