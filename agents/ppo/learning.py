"""The PPO learner: GAE, then one jitted update over epochs x minibatches.

A learner step takes one rollout and
  1. computes advantages with rlax (jitted, on the `[T, N]` stream),
  2. cuts the stream into training sequences (`rollout.cut_*`),
  3. runs `num_epochs` x `num_minibatches` gradient steps as ONE jitted
     function (a `lax.scan` over epochs around a `lax.scan` over
     minibatches, PureJaxRL-style), with the KL early stop as a flag that
     turns the remaining steps into no-ops,
  4. merges the rollout's observations into the running normaliser, after
     the update, so acting and learning always share one normalisation.
All randomness comes from (seed, iteration): a restored learner continues
exactly as an uninterrupted one.
"""

import functools
from typing import Any, NamedTuple, Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np
import optax

from agents import core
from agents import mirror as mirror_lib
from agents import networks as networks_lib
from agents import normalization
from agents.ppo import config as config_lib
from agents.ppo import losses
from agents.ppo import rollout as rollout_lib


class TrainingState(NamedTuple):
  params: Any
  opt_state: Any


def make_optimizer(
    config: config_lib.PPOConfig) -> optax.GradientTransformation:
  """Adam per network, each gradient clipped to its own global norm."""

  def per_network(learning_rate):
    return optax.chain(optax.clip_by_global_norm(config.max_grad_norm),
                       optax.adam(learning_rate, eps=config.adam_eps))

  def labels(params):
    return {name: jax.tree.map(lambda _, n=name: n, tree)
            for name, tree in params.items()}

  return optax.multi_transform(
      {'actor': per_network(config.learning_rate),
       'critic': per_network(config.critic_learning_rate)}, labels)


def _time_major(x):
  return jnp.swapaxes(x, 0, 1)


def make_loss(networks: networks_lib.PPONetworks, config: config_lib.PPOConfig,
              mirror_maps: Optional[mirror_lib.MirrorMaps]):
  """Returns loss(params, minibatch, normalizer) -> (total, metrics)."""
  use_mirror = mirror_maps is not None and config.mirror_cost > 0

  def loss_fn(params, batch: rollout_lib.Batch, normalizer):
    first = _time_major(batch.first)
    obs = normalization.normalize(batch.observation, normalizer,
                                  config.observation_clip)
    mean, log_std, _ = networks.actor_apply(
        params['actor'], _time_major(obs), first, batch.initial_state['actor'])
    value, _ = networks.critic_apply(
        params['critic'], _time_major(obs), first,
        batch.initial_state['critic'])
    mean, log_std, value = map(_time_major, (mean, log_std, value))

    log_prob = losses.gaussian_log_prob(batch.action, mean, log_std)
    ratio = jnp.exp(log_prob - batch.log_prob)
    mask = batch.mask
    policy_loss = losses.clipped_surrogate_loss(
        ratio, batch.advantage, mask, config.clip_epsilon)
    value_loss = losses.value_loss(value, batch.target, mask)
    entropy = losses.masked_mean(losses.gaussian_entropy(log_std), mask)
    total = (policy_loss + config.value_cost * value_loss
             - config.entropy_cost * entropy)

    metrics = {
        'policy_loss': policy_loss,
        'value_loss': value_loss,
        'entropy': entropy,
        'approx_kl': losses.masked_mean(losses.gaussian_kl(
            batch.mean, batch.log_std, mean, log_std), mask),
        'clip_fraction': losses.masked_mean(
            (jnp.abs(ratio - 1.0) > config.clip_epsilon).astype(jnp.float32),
            mask),
        'valid_steps': jnp.sum(mask.astype(jnp.float32)),
    }
    if use_mirror:
      mirrored_obs = normalization.normalize(
          batch.observation[..., mirror_maps.obs_perm] * mirror_maps.obs_sign,
          normalizer, config.observation_clip)
      mirrored_mean, _, _ = networks.actor_apply(
          params['actor'], _time_major(mirrored_obs), first,
          batch.initial_state['mirror'])
      mirror_loss = losses.mirror_loss(
          mean, _time_major(mirrored_mean), mirror_maps.act_perm,
          mirror_maps.act_sign, mask)
      total = total + config.mirror_cost * mirror_loss
      metrics['mirror_loss'] = mirror_loss
    metrics['total_loss'] = total
    return total, metrics

  return loss_fn


def make_update(loss_fn, optimizer, config: config_lib.PPOConfig):
  """Returns the jitted update(state, batch, normalizer, key)."""

  def minibatch_step(carry, minibatch):
    state, stopped, normalizer, train_actor = carry
    (_, metrics), grads = jax.value_and_grad(loss_fn, has_aux=True)(
        state.params, minibatch, normalizer)
    # The KL is that of the parameters before this step, i.e. it measures the
    # steps already taken; past the target we stop for the whole iteration.
    apply = jnp.logical_not(stopped) & (metrics['valid_steps'] > 0)
    if config.target_kl is not None:
      apply &= metrics['approx_kl'] <= config.target_kl
      stopped = stopped | (metrics['approx_kl'] > config.target_kl)
    updates, opt_state = optimizer.update(grads, state.opt_state, state.params)
    params = optax.apply_updates(state.params, updates)
    keep = lambda new, old, flag=apply: jax.tree.map(
        lambda n, o: jnp.where(flag, n, o), new, old)
    # Critic warm-up: the actor's parameters and Adam state stay untouched.
    params = dict(params, actor=keep(params['actor'], state.params['actor'], train_actor))
    inner = dict(opt_state.inner_states)
    inner['actor'] = keep(inner['actor'], state.opt_state.inner_states['actor'], train_actor)
    opt_state = opt_state._replace(inner_states=inner)
    state = TrainingState(keep(params, state.params),
                          keep(opt_state, state.opt_state))
    metrics['applied'] = apply.astype(jnp.float32)
    return (state, stopped, normalizer, train_actor), metrics

  def epoch(carry, key):
    state, stopped, normalizer, train_actor, batch = carry
    num_sequences = batch.mask.shape[0]
    per_minibatch = num_sequences // config.num_minibatches
    order = jax.random.permutation(key, num_sequences)
    minibatches = jax.tree.map(
        lambda x: x[order].reshape(
            (config.num_minibatches, per_minibatch) + x.shape[1:]), batch)
    (state, stopped, _, _), metrics = jax.lax.scan(
        minibatch_step, (state, stopped, normalizer, train_actor), minibatches)
    return (state, stopped, normalizer, train_actor, batch), metrics

  def update(state, batch: rollout_lib.Batch, normalizer, key, train_actor=True):
    if config.normalize_advantages:
      mean = losses.masked_mean(batch.advantage, batch.mask)
      std = jnp.sqrt(losses.masked_mean((batch.advantage - mean) ** 2,
                                        batch.mask))
      batch = batch._replace(advantage=(batch.advantage - mean) / (std + 1e-4))
    keys = jax.random.split(key, config.num_epochs)
    (state, _, _, _, _), metrics = jax.lax.scan(
        epoch, (state, jnp.array(False), normalizer, jnp.asarray(train_actor), batch),
        keys)
    applied = metrics.pop('applied')
    count = jnp.maximum(jnp.sum(applied), 1.0)
    # Average over the minibatches that were applied (the pre-step values).
    summary = {k: jnp.sum(v * applied) / count for k, v in metrics.items()}
    summary['updates_applied'] = jnp.sum(applied)
    summary['early_stopped'] = (
        jnp.sum(applied) < config.num_epochs * config.num_minibatches)
    return state, summary

  return jax.jit(update)


class PPOLearner(core.Learner):
  """Recurrent PPO learner; also the actors' variable source."""

  def __init__(self, networks: networks_lib.PPONetworks,
               config: config_lib.PPOConfig, seed: int,
               mirror_maps: Optional[mirror_lib.MirrorMaps] = None):
    config.validate()
    self._networks = networks
    self._config = config
    self._mirror_maps = mirror_maps if config.mirror_cost > 0 else None
    self._key = jax.random.fold_in(jax.random.PRNGKey(seed), 0)
    self._optimizer = make_optimizer(config)
    params = networks.init(jax.random.fold_in(self._key, 2**20))
    self._state = TrainingState(params, self._optimizer.init(params))
    self._normalizer = normalization.RunningStatistics.create(
        networks.observation_size)
    self._iteration = 0
    self._advantages = jax.jit(functools.partial(
        losses.generalized_advantages, gamma=config.discount,
        lam=config.gae_lambda))
    self._update = make_update(make_loss(networks, config, self._mirror_maps),
                               self._optimizer, config)

  @property
  def iteration(self) -> int:
    return self._iteration

  @property
  def uses_mirror(self) -> bool:
    return self._mirror_maps is not None

  def zero_state(self, batch_size: int) -> dict:
    """The zero recurrent state of every network the learner unrolls."""
    state = {'actor': self._networks.actor_initial_state(batch_size),
             'critic': self._networks.critic_initial_state(batch_size)}
    if self.uses_mirror:
      state['mirror'] = self._networks.actor_initial_state(batch_size)
    return state

  def normalizer_params(self) -> normalization.NormalizerParams:
    return self._normalizer.params(self._config.normalize_observations)

  def make_batch(self, rollout: rollout_lib.Rollout) -> rollout_lib.Batch:
    """Advantages and the cut into training sequences."""
    advantage, target = self._advantages(
        jnp.asarray(rollout.reward), jnp.asarray(rollout.discount),
        jnp.asarray(rollout.last), jnp.asarray(rollout.value))
    advantage, target = np.asarray(advantage), np.asarray(target)
    if self._config.sequence_mode == 'chunks':
      return rollout_lib.cut_chunks(rollout, advantage, target,
                                    self._config.sequence_length)
    return rollout_lib.cut_episodes(
        rollout, advantage, target, self._config.sequence_length,
        self._config.num_minibatches, self.zero_state)

  def step(self, rollout: rollout_lib.Rollout) -> dict[str, float]:
    batch = self.make_batch(rollout)
    key = jax.random.fold_in(self._key, self._iteration)
    train_actor = self._iteration >= self._config.critic_warmup_iterations
    self._state, metrics = self._update(self._state, batch,
                                        self.normalizer_params(), key,
                                        jnp.asarray(train_actor))
    metrics = {k: float(v) for k, v in metrics.items()}
    metrics['explained_variance'] = _explained_variance(batch)
    self._normalizer.update(rollout.observation.reshape(
        -1, rollout.observation.shape[-1]))
    self._iteration += 1
    return metrics

  def get_variables(self, names: Sequence[str]) -> list[Any]:
    table = {'params': lambda: self._state.params,
             'normalizer': self.normalizer_params,
             'iteration': lambda: self._iteration}
    return [table[name]() for name in names]

  def save(self) -> dict:
    return {'params': jax.tree.map(np.asarray, self._state.params),
            'opt_state': jax.tree.map(np.asarray, self._state.opt_state),
            'normalizer': self._normalizer.save(),
            'iteration': np.asarray(self._iteration, np.int64)}

  def restore(self, state: dict) -> None:
    self._state = TrainingState(
        jax.tree.map(jnp.asarray, state['params']),
        jax.tree.map(jnp.asarray, state['opt_state']))
    self._normalizer.restore(state['normalizer'])
    self._iteration = int(state['iteration'])


def _explained_variance(batch: rollout_lib.Batch) -> float:
  """1 - Var(R - V) / Var(R) of the collection-time critic, over valid steps."""
  mask = np.asarray(batch.mask)
  target = np.asarray(batch.target)[mask]
  value = target - np.asarray(batch.advantage)[mask]
  variance = np.var(target)
  return float(1.0 - np.var(target - value) / variance) if variance > 0 else 0.0
