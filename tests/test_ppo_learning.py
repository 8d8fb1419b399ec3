"""PPO learns a control task, and a memory task that only an LSTM can do."""

import functools

import numpy as np
import pytest

import toy_envs


def mean_return(results, last):
  return float(np.nanmean([r['episode_return'] for r in results[-last:]]))


@pytest.mark.slow
def test_learns_point_mass_with_mirror_loss():
  # Random policy: about -1.6 per 40-step episode; a good one about 33.
  config = toy_envs.tiny_config(
      hidden_sizes=(32,), critic_hidden_sizes=(32,), num_envs=8,
      rollout_length=128, sequence_length=32, num_minibatches=4, num_epochs=4,
      discount=0.95, mirror_cost=1.0)
  agent, results = toy_envs.train_iterations(toy_envs.PointMass, config, 45)
  assert agent.learner.uses_mirror
  assert results[0]['episode_return'] < 5.0
  assert mean_return(results, 3) > 24.0
  assert np.isfinite(results[-1]['mirror_loss'])


MEMORY = functools.partial(toy_envs.CueRecall, delay=6)


def memory_config(**overrides):
  return toy_envs.tiny_config(**dict(dict(
      hidden_sizes=(32,), critic_hidden_sizes=(32,), num_envs=8,
      rollout_length=80, sequence_length=20, num_minibatches=4, num_epochs=4,
      learning_rate=3e-3, critic_learning_rate=3e-3, max_grad_norm=1.0),
      **overrides))


@pytest.mark.slow
@pytest.mark.parametrize('mode,length', [('chunks', 20), ('episodes', 8)])
def test_lstm_recalls_a_cue(mode, length):
  # Query reward is 1 - (a - cue)^2: at most ~0.91 under the 0.3 action noise.
  _, results = toy_envs.train_iterations(
      MEMORY, memory_config(sequence_mode=mode, sequence_length=length), 25)
  assert mean_return(results, 5) > 0.6


@pytest.mark.slow
def test_feed_forward_policy_of_the_same_size_cannot_recall():
  # Without memory the best answer is 0, worth 1 - 1 - 0.09 = -0.09.
  _, results = toy_envs.train_iterations(MEMORY, memory_config(core='mlp'), 25)
  assert mean_return(results, 5) < 0.2


@pytest.mark.slow
def test_first_minibatch_sees_ratio_one_and_kl_stop_skips_the_rest():
  config = toy_envs.tiny_config(num_epochs=1, num_minibatches=1)
  _, results = toy_envs.train_iterations(toy_envs.PointMass, config, 1)
  # Measured before its own step, the one minibatch sees the old policy; the
  # reported KL is that of the step taken.
  assert results[0]['minibatch_kl'] == pytest.approx(0.0, abs=1e-7)
  assert results[0]['approx_kl'] > 1e-7
  assert results[0]['clip_fraction'] == 0.0

  config = toy_envs.tiny_config(num_epochs=3, num_minibatches=2, target_kl=1e-9)
  _, results = toy_envs.train_iterations(toy_envs.PointMass, config, 1)
  # The second minibatch finds the first step past the target and undoes it.
  assert results[0]['updates_applied'] == 0
  assert results[0]['approx_kl'] == pytest.approx(0.0, abs=1e-9)
  assert results[0]['early_stopped'] == 1.0


@pytest.mark.slow
def test_critic_warmup_leaves_the_actor_and_its_adam_state_untouched():
  import jax  # pylint: disable=import-outside-toplevel
  config = toy_envs.tiny_config(critic_warmup_iterations=2, target_kl=None)
  agent, _ = toy_envs.train_iterations(toy_envs.PointMass, config, 0)
  before = agent.learner.save()
  agent, results = toy_envs.train_iterations(toy_envs.PointMass, config, 2)
  during = agent.learner.save()
  same = lambda a, b: all(np.array_equal(x, y) for x, y in zip(
      jax.tree.leaves(a), jax.tree.leaves(b)))
  assert same(before['params']['actor'], during['params']['actor'])
  assert same(before['opt_state'][0]['actor'], during['opt_state'][0]['actor'])
  assert not same(before['params']['critic'], during['params']['critic'])
  assert results[-1]['updates_applied'] > 0
  agent, _ = toy_envs.train_iterations(toy_envs.PointMass, config, 3)
  assert not same(before['params']['actor'], agent.learner.save()['params']['actor'])


@pytest.mark.slow
def test_value_scale_multiplies_the_critics_head():
  import jax  # pylint: disable=import-outside-toplevel
  import jax.numpy as jnp  # pylint: disable=import-outside-toplevel
  from agents.ppo import networks  # pylint: disable=import-outside-toplevel
  plain = networks.make_networks(3, 2, toy_envs.tiny_config())
  scaled = networks.make_networks(3, 2, toy_envs.tiny_config(value_scale=20.0))
  params = plain.init(jax.random.PRNGKey(0))['critic']
  obs, first = jnp.ones((4, 1, 3)), jnp.zeros((4, 1), bool)
  v1, _ = plain.critic_apply(params, obs, first, plain.critic_initial_state(1))
  v20, _ = scaled.critic_apply(params, obs, first, scaled.critic_initial_state(1))
  np.testing.assert_allclose(v20, 20.0 * v1, rtol=1e-5)
