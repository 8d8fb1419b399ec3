"""The jitted PPO update on a hand-made batch: the KL it reports, the trust
region, the half-batch gradient and its signal read, the adaptive rate, and
the residual head's initialisation (issue 29)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from agents.ppo import networks as networks_lib
from agents.ppo import normalization
from agents.ppo import config as config_lib
from agents.ppo import learning
from agents.ppo import losses
from agents.ppo import rollout as rollout_lib

OBS, ACT, SEQUENCES, LENGTH = 5, 3, 8, 6


def make(**overrides):
  values = dict(hidden_sizes=(8,), critic_hidden_sizes=(8,), num_envs=2,
                rollout_length=24, sequence_length=LENGTH, num_minibatches=2,
                num_epochs=1, learning_rate=1e-2, critic_learning_rate=1e-2,
                max_grad_norm=1.0, init_std=0.3, target_kl=None, mirror_cost=0.0)
  values.update(overrides)
  config = config_lib.PPOConfig(**values)
  networks = networks_lib.make_networks(OBS, ACT, config)
  return config, networks


def batch_for(networks, params, seed=0):
  """A batch whose behaviour policy is `params`' own actor."""
  rng = np.random.RandomState(seed)
  obs = rng.randn(SEQUENCES, LENGTH, OBS).astype(np.float32)
  first = np.zeros((SEQUENCES, LENGTH), bool)
  state = {'actor': networks.actor_initial_state(SEQUENCES),
           'critic': networks.critic_initial_state(SEQUENCES)}
  mean, log_std, _ = networks.actor_apply(params['actor'], jnp.swapaxes(obs, 0, 1),
                                          jnp.swapaxes(first, 0, 1), state['actor'])
  mean, log_std = np.swapaxes(mean, 0, 1), np.swapaxes(log_std, 0, 1)
  action = mean + np.exp(log_std) * rng.randn(*mean.shape).astype(np.float32)
  return rollout_lib.Batch(
      observation=obs, first=first, action=action, mean=mean, log_std=log_std,
      log_prob=np.asarray(losses.gaussian_log_prob(action, mean, log_std)),
      advantage=rng.randn(SEQUENCES, LENGTH).astype(np.float32),
      target=rng.randn(SEQUENCES, LENGTH).astype(np.float32),
      mask=np.ones((SEQUENCES, LENGTH), bool), initial_state=state)


def update_once(config, networks, seed=0):
  optimizer = learning.make_optimizer(config)
  params = networks.init(jax.random.PRNGKey(seed))
  state = learning.TrainingState(params, optimizer.init(params))
  batch = batch_for(networks, params, seed)
  normalizer = normalization.RunningStatistics.create(OBS).params(False)
  update = learning.make_update(learning.make_loss(networks, config, None),
                                learning.make_policy_kl(networks, config), optimizer,
                                config)
  new_state, summary = update(state, batch, normalizer, jax.random.PRNGKey(1))
  return state, new_state, summary, batch, normalizer


@pytest.mark.slow
def test_reported_kl_is_that_of_the_final_parameters_over_the_rollout():
  config, networks = make(num_minibatches=1)
  _, new_state, summary, batch, normalizer = update_once(config, networks)
  kl = learning.make_policy_kl(networks, config)
  # The one minibatch measured before its own step: the old policy, KL 0.
  assert float(summary['minibatch_kl']) == pytest.approx(0.0, abs=1e-7)
  direct = float(kl(new_state.params['actor'], batch, normalizer))
  assert direct > 1e-6
  assert float(summary['approx_kl']) == pytest.approx(direct, rel=1e-5)


def test_kl_of_an_unchanged_policy_is_zero_and_of_a_shifted_mean_is_known():
  config, networks = make()
  params = networks.init(jax.random.PRNGKey(0))
  batch = batch_for(networks, params)
  normalizer = normalization.RunningStatistics.create(OBS).params(False)
  kl = learning.make_policy_kl(networks, config)
  assert float(kl(params['actor'], batch, normalizer)) == pytest.approx(0.0, abs=1e-9)
  shifted = jax.tree.map(lambda x: x, params['actor'])
  shifted['mean']['b'] = shifted['mean']['b'] + 0.3
  # Same std 0.3, mean moved by 0.3 in each of 3 dimensions: 3 x 0.5 = 1.5.
  assert float(kl(shifted, batch, normalizer)) == pytest.approx(1.5, rel=1e-4)


@pytest.mark.slow
def test_trust_region_undoes_the_step_that_crossed_the_target():
  config, networks = make(num_epochs=2, target_kl=1e-12)
  state, new_state, summary, _, _ = update_once(config, networks)
  # Step 1 is taken (KL 0 before it); minibatch 2 finds it past the target
  # and undoes it: the actor ends where it began, and the report says so.
  assert float(summary['updates_applied']) == 0.0
  assert bool(summary['early_stopped'])
  for before, after in zip(jax.tree.leaves(state.params), jax.tree.leaves(new_state.params)):
    np.testing.assert_array_equal(before, after)
  assert float(summary['approx_kl']) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.slow
def test_without_a_target_every_step_is_taken_and_logged():
  config, networks = make(num_epochs=3)
  _, _, summary, _, _ = update_once(config, networks)
  assert float(summary['updates_applied']) == 6.0
  assert not bool(summary['early_stopped'])
  assert -1.0 <= float(summary['grad_cosine']) <= 1.0
  assert float(summary['actor_grad_norm']) > 0 and float(summary['critic_grad_norm']) > 0
  assert 0.0 <= float(summary['grad_clipped']) <= 1.0


def test_half_batch_gradients_average_to_the_whole_minibatch_gradient():
  """Halves with unequal valid steps: the weighted average is exact."""
  def loss_fn(params, batch, _):
    per_step = (params['w'] * batch.observation[..., 0]) ** 2
    value = losses.masked_mean(per_step, batch.mask)
    return value, {'approx_kl': value, 'valid_steps': jnp.sum(batch.mask.astype(jnp.float32))}

  rng = np.random.RandomState(0)
  batch = rollout_lib.Batch(
      observation=rng.randn(4, 3, 1).astype(np.float32), first=None, action=None,
      mean=None, log_std=None, log_prob=None, advantage=None, target=None,
      mask=np.array([[1, 1, 1], [1, 0, 0], [1, 1, 0], [0, 0, 0]], bool),
      initial_state=None)
  params = {'actor': {'w': jnp.asarray(0.7)}, 'critic': {}}
  wrapped = lambda p, b, n: loss_fn(p['actor'], b, n)
  grads, metrics = learning.make_gradient(wrapped, 4)(params, batch, None)
  whole = jax.grad(lambda p: wrapped(p, batch, None)[0])(params)
  np.testing.assert_allclose(grads['actor']['w'], whole['actor']['w'], rtol=1e-6)
  assert float(metrics['valid_steps']) == 6.0
  # Two halves of the same sign: the cosine of one-parameter gradients is 1.
  assert float(metrics['grad_cosine']) == pytest.approx(1.0)
  # An odd minibatch is not split, and says it has no signal read.
  _, metrics = learning.make_gradient(wrapped, 3)(params, batch, None)
  assert np.isnan(float(metrics['grad_cosine']))


@pytest.mark.parametrize('kl,expected', [(0.05, 1 / 1.5), (0.002, 1.5), (0.01, 1.0)])
def test_adaptive_rate_follows_the_kl(kl, expected):
  config = config_lib.PPOConfig(learning_rate=1e-3, adaptive_kl=0.01)
  assert learning.adapt_learning_rate_scale(1.0, kl, config) == pytest.approx(expected)
  # Bounded: 1e-2 / 1e-3 at most.
  assert learning.adapt_learning_rate_scale(10.0, 1e-6, config) == pytest.approx(10.0)
  fixed = config_lib.PPOConfig(learning_rate=1e-3)
  assert learning.adapt_learning_rate_scale(1.0, kl, fixed) == 1.0


@pytest.mark.slow
def test_actor_rate_scale_scales_the_actors_step_only():
  config, networks = make(num_minibatches=1)
  optimizer = learning.make_optimizer(config)
  params = networks.init(jax.random.PRNGKey(0))
  state = learning.TrainingState(params, optimizer.init(params))
  batch = batch_for(networks, params)
  normalizer = normalization.RunningStatistics.create(OBS).params(False)
  update = learning.make_update(learning.make_loss(networks, config, None),
                                learning.make_policy_kl(networks, config), optimizer,
                                config)
  moved = {}
  for scale in (1.0, 0.5):
    new_state, _ = update(state, batch, normalizer, jax.random.PRNGKey(1), True, scale)
    moved[scale] = jax.tree.map(lambda a, b: np.asarray(a - b), new_state.params, params)
  for one, half in zip(jax.tree.leaves(moved[1.0]['actor']), jax.tree.leaves(moved[0.5]['actor'])):
    np.testing.assert_allclose(half, 0.5 * one, rtol=1e-4, atol=1e-9)
  for one, half in zip(jax.tree.leaves(moved[1.0]['critic']), jax.tree.leaves(moved[0.5]['critic'])):
    np.testing.assert_allclose(half, one, rtol=1e-6)


@pytest.mark.slow
def test_residual_head_starts_small_but_lets_the_lstm_learn():
  """A zero head gives the LSTM exactly zero gradient; the default small
  head gives it a gradient while its outputs stay within 0.01 rad."""
  obs = jax.random.normal(jax.random.PRNGKey(3), (20, 4, 30))
  first = jnp.zeros((20, 4), bool).at[0].set(True)

  def lstm_gradient_and_output(residual_init_std):
    config = config_lib.PPOConfig(hidden_sizes=(16, 16), residual_init_std=residual_init_std)
    networks = networks_lib.make_networks(30, 12, config, residual=True)
    params = networks.init(jax.random.PRNGKey(0))['actor']
    state = networks.actor_initial_state(4)
    mean_of = lambda p: networks.actor_apply(p, obs, first, state)[0]
    grads = jax.grad(lambda p: jnp.sum(mean_of(p) * obs[..., :12]))(params)
    lstm = sum(float(jnp.sum(jnp.abs(g))) for k, v in grads.items() if 'lstm' in k
               for g in jax.tree.leaves(v))
    return lstm, float(jnp.max(jnp.abs(mean_of(params))))

  zero_gradient, zero_output = lstm_gradient_and_output(0.0)
  assert zero_gradient == 0.0 and zero_output == 0.0
  gradient, output = lstm_gradient_and_output(1e-3)
  assert gradient > 0.0
  assert 0.0 < output < 0.01


def test_std_scales_set_each_action_dimensions_noise():
  config = config_lib.PPOConfig(init_std=0.2, std_scales=(1.0, 1.0, 0.1))
  np.testing.assert_allclose(np.exp(networks_lib.initial_log_stds(config, 3)),
                             [0.2, 0.2, 0.02], rtol=1e-6)
  with pytest.raises(ValueError, match='std_scales'):
    networks_lib.initial_log_stds(config, 4)
  with pytest.raises(ValueError, match='std_scales'):
    config_lib.PPOConfig(std_scales=(1.0, 0.0)).validate()
  learnt = config_lib.PPOConfig(init_std=0.2, std_scales=(1.0, 0.5), learn_std=True,
                                hidden_sizes=(4,), critic_hidden_sizes=(4,))
  networks = networks_lib.make_networks(3, 2, learnt)
  params = networks.init(jax.random.PRNGKey(0))
  np.testing.assert_allclose(np.exp(params['actor']['~']['log_std']), [0.2, 0.1], rtol=1e-6)
