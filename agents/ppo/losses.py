"""PPO's pieces as small pure functions: GAE, the surrogate, value, entropy,
KL and the mirror loss. All masked losses average over valid steps only.
"""

import jax
import jax.numpy as jnp
import rlax

# log(2 pi) as float32 arithmetic gives it (float(jnp.log(2 * jnp.pi)), the
# value every shipped controller was trained with), written out: computing it
# here would start JAX's backend at import, and worker processes are forked
# from a server that has imported this module but must hold no JAX threads.
_LOG_2PI = 1.8378770351409912


def gaussian_log_prob(action, mean, log_std):
  """Log density of a diagonal Gaussian, summed over the action axis."""
  z = (action - mean) * jnp.exp(-log_std)
  return jnp.sum(-0.5 * z ** 2 - log_std - 0.5 * _LOG_2PI, axis=-1)


def gaussian_entropy(log_std):
  """Entropy of a diagonal Gaussian, summed over the action axis."""
  return jnp.sum(log_std + 0.5 * (1.0 + _LOG_2PI), axis=-1)


def gaussian_kl(mean_p, log_std_p, mean_q, log_std_q):
  """KL(p || q) of diagonal Gaussians, summed over the action axis."""
  var_p = jnp.exp(2 * log_std_p)
  var_q = jnp.exp(2 * log_std_q)
  return jnp.sum(log_std_q - log_std_p
                 + (var_p + (mean_p - mean_q) ** 2) / (2 * var_q) - 0.5,
                 axis=-1)


def gae_inputs(reward, discount, last, value, gamma):
  """Turns a dm_env stream into GAE inputs that tell ends of episodes apart.

  The stream of one environment holds time steps ts_0..ts_T; the policy ran on
  each ts_t (t < T) and `value[t]` is the critic on ts_t (value[T] on ts_T).
  Arrays are time-major `[T, ...]`:

    reward[t], discount[t]: of ts_{t+1} (the step's outcome).
    last[t]: ts_t itself is LAST, so step t is the auto-reset slot, not a
      transition.

  A fall arrives as ts_{t+1} LAST with discount 0: no bootstrap. A time limit
  arrives as LAST with discount 1: the critic's value on that final
  observation (value[t+1], computed with the episode's own LSTM state) is the
  bootstrap. The auto-reset slot after either gets TD error 0 and discount 0,
  so the advantage trace neither leaks into the next episode nor disturbs the
  bootstrap.

  Returns:
    (r_t, discount_t) for `rlax.truncated_generalized_advantage_estimation`.
  """
  r_t = jnp.where(last, value[:-1], reward)
  discount_t = jnp.where(last, 0.0, gamma * discount)
  return r_t, discount_t


def generalized_advantages(reward, discount, last, value, gamma, lam):
  """GAE through rlax on a time-major stream `[T, N]` (value `[T + 1, N]`).

  Returns:
    (advantages, returns), each `[T, N]`; returns are advantages + values.
  """
  r_t, discount_t = gae_inputs(reward, discount, last, value, gamma)
  gae = jax.vmap(rlax.truncated_generalized_advantage_estimation,
                 in_axes=(1, 1, None, 1), out_axes=1)
  advantages = gae(r_t, discount_t, lam, value)
  advantages = jax.lax.stop_gradient(advantages)
  return advantages, advantages + value[:-1]


def masked_mean(x, mask):
  """Mean of `x` over the entries where `mask` is 1 (0 if there are none)."""
  mask = mask.astype(x.dtype)
  return jnp.sum(x * mask) / jnp.maximum(jnp.sum(mask), 1.0)


def clipped_surrogate_loss(ratio, advantage, mask, epsilon):
  """PPO's clipped surrogate (to minimise), averaged over valid steps.

  Masked steps get advantage 0, which makes their min(rA, clip(r)A) term
  exactly 0; rescaling rlax's plain mean by size / valid count then gives the
  mean over valid steps.
  """
  mask = mask.astype(ratio.dtype)
  loss = rlax.clipped_surrogate_pg_loss(
      ratio.reshape(-1), (advantage * mask).reshape(-1), epsilon)
  return loss * mask.size / jnp.maximum(jnp.sum(mask), 1.0)


def value_loss(value, target, mask):
  """0.5 (R - V)^2 over valid steps (unclipped, as in the public framework)."""
  return masked_mean(0.5 * (target - value) ** 2, mask)


def mirror_loss(mean, mirrored_mean, act_perm, act_sign, mask):
  """Symmetry loss 4 * mean_a (mu(s) - M_a mu(M_s s))^2 over valid steps.

  `mirrored_mean` is the actor's mean on the mirrored observation sequence;
  mirroring it back and stopping its gradient makes this a target the policy
  moves towards (the framework's form). Unlike the framework, padded steps
  are masked out.
  """
  target = jax.lax.stop_gradient(mirrored_mean[..., act_perm] * act_sign)
  per_step = 4.0 * jnp.mean((mean - target) ** 2, axis=-1)
  return masked_mean(per_step, mask)
