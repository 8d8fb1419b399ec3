"""GAE (termination vs truncation), surrogate, value, entropy, KL, mirror."""

import jax.numpy as jnp
import numpy as np
import pytest

from agents.ppo import losses


def numpy_gae(reward, discount, last, value, gamma, lam):
  """Reference GAE written episode by episode, for one environment stream.

  Step t is a transition unless ts_t is LAST (then it is the auto-reset
  slot). A transition into a LAST step bootstraps with gamma * discount *
  V(final observation): discount 0 (a fall) removes it, discount 1 (a time
  limit) keeps it; the trace never continues past it.
  """
  steps = len(reward)
  advantage = np.zeros(steps)
  running = 0.0
  for t in reversed(range(steps)):
    if last[t]:
      running = 0.0
      continue
    delta = reward[t] + gamma * discount[t] * value[t + 1] - value[t]
    episode_ends_next = t + 1 < steps and last[t + 1]
    running = delta if episode_ends_next else (
        delta + gamma * lam * discount[t] * running)
    advantage[t] = running
  return advantage


def stream():
  """Episode A terminates (fall) at t=3, episode B is truncated at t=7,
  episode C runs past the end of the rollout (bootstrap from value[T])."""
  #                 0    1    2    3(L) 4(F) 5    6    7(L) 8(F) 9
  last = np.array([0, 0, 0, 1, 0, 0, 0, 1, 0, 0], bool)
  reward = np.array([1.0, 2.0, 3.0, 0.0, 0.5, 0.25, 1.5, 0.0, 1.0, -1.0])
  # 2 -> 3 is a fall.
  discount = np.array([1, 1, 0, 1, 1, 1, 1, 1, 1, 1], float)
  value = np.array([0.3, -0.2, 0.1, 5.0, 0.4, 0.6, -0.3, 7.0, 0.2, 0.9, 2.0])
  return reward, discount, last, value


@pytest.mark.parametrize('gamma,lam', [(0.95, 0.95), (0.99, 1.0), (0.9, 0.0)])
def test_gae_matches_numpy_reference_with_termination_and_truncation(
    gamma, lam):
  reward, discount, last, value = stream()
  got, returns = losses.generalized_advantages(
      jnp.asarray(reward[:, None], jnp.float32),
      jnp.asarray(discount[:, None], jnp.float32), jnp.asarray(last[:, None]),
      jnp.asarray(value[:, None], jnp.float32), gamma, lam)
  want = numpy_gae(reward, discount, last, value, gamma, lam)
  np.testing.assert_allclose(np.asarray(got)[:, 0], want, rtol=1e-5, atol=1e-5)
  np.testing.assert_allclose(np.asarray(returns)[:, 0], want + value[:-1],
                             rtol=1e-5, atol=1e-5)


def test_fall_does_not_bootstrap_but_time_limit_does():
  reward, discount, last, value = stream()
  gamma = 0.9
  adv, _ = losses.generalized_advantages(
      jnp.asarray(reward[:, None], jnp.float32),
      jnp.asarray(discount[:, None], jnp.float32), jnp.asarray(last[:, None]),
      jnp.asarray(value[:, None], jnp.float32), gamma, 0.0)
  adv = np.asarray(adv)[:, 0]
  # Fall at step 2 -> 3: value[3] = 5 (the fallen state's value) is ignored.
  assert adv[2] == pytest.approx(3.0 - 0.1)
  # Time limit at step 6 -> 7: bootstrap from the final observation's value.
  assert adv[6] == pytest.approx(1.5 + gamma * 7.0 - (-0.3), rel=1e-6)
  # Auto-reset slots carry no advantage.
  assert adv[3] == 0.0 and adv[7] == 0.0
  # The rollout's end bootstraps from value[T].
  assert adv[9] == pytest.approx(-1.0 + gamma * 2.0 - 0.9, rel=1e-6)


def test_surrogate_at_ratio_one_is_minus_mean_advantage():
  advantage = jnp.array([[1.0, -2.0, 0.5], [3.0, 7.0, -1.0]])
  mask = jnp.array([[1, 1, 1], [1, 0, 1]], bool)
  loss = losses.clipped_surrogate_loss(
      jnp.ones_like(advantage), advantage, mask, 0.2)
  assert float(loss) == pytest.approx(-(1.0 - 2.0 + 0.5 + 3.0 - 1.0) / 5)


def test_surrogate_clips_ratio():
  advantage = jnp.array([2.0, 2.0, -2.0])
  ratio = jnp.array([1.5, 0.5, 0.5])
  loss = losses.clipped_surrogate_loss(ratio, advantage, jnp.ones(3, bool), 0.2)
  # min(1.5*2, 1.2*2) = 2.4; min(0.5*2, 0.8*2) = 1.0; min(-1, -1.6) = -1.6.
  assert float(loss) == pytest.approx(-(2.4 + 1.0 - 1.6) / 3)


def test_value_loss_ignores_masked_steps():
  loss = losses.value_loss(jnp.array([1.0, 0.0, 100.0]),
                           jnp.array([3.0, 1.0, 0.0]),
                           jnp.array([1, 1, 0], bool))
  assert float(loss) == pytest.approx(0.5 * (4.0 + 1.0) / 2)


def test_gaussian_log_prob_entropy_and_kl():
  mean = np.array([0.5, -1.0])
  log_std = np.log(np.array([0.13, 2.0]))
  action = np.array([0.2, 0.0])
  std = np.exp(log_std)
  want = np.sum(-0.5 * ((action - mean) / std) ** 2 - log_std
                - 0.5 * np.log(2 * np.pi))
  got = losses.gaussian_log_prob(action, mean, log_std)
  assert float(got) == pytest.approx(want, rel=1e-5)
  assert float(losses.gaussian_entropy(log_std)) == pytest.approx(
      np.sum(0.5 * np.log(2 * np.pi * np.e * std ** 2)), rel=1e-5)
  kl = losses.gaussian_kl(mean, log_std, mean, log_std)
  assert float(kl) == pytest.approx(0.0, abs=1e-6)
  # Same std, shifted mean: KL = sum (dmu)^2 / (2 sigma^2).
  kl = losses.gaussian_kl(mean, log_std, mean + 0.1, log_std)
  assert float(kl) == pytest.approx(np.sum(0.01 / (2 * std ** 2)), rel=1e-4)


def test_mirror_loss_zero_for_symmetric_policy_and_known_otherwise():
  act_perm = jnp.array([1, 0])
  act_sign = jnp.array([1.0, -1.0])
  mean = jnp.array([[0.3, -0.2]])
  # A symmetric policy's mirrored output, mirrored back, is its own output.
  mirrored = jnp.array([[0.2, 0.3]])  # M_a(mirrored) = [0.3, -0.2] = mean.
  mask = jnp.ones((1,), bool)
  got = losses.mirror_loss(mean, mirrored, act_perm, act_sign, mask)
  assert float(got) == pytest.approx(0.0)
  zero = jnp.zeros((1, 2))
  got = losses.mirror_loss(mean, zero, act_perm, act_sign, mask)
  assert float(got) == pytest.approx(4 * (0.09 + 0.04) / 2)
