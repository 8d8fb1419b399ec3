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
from agents.ppo import mirror as mirror_lib
from agents.ppo import networks as networks_lib
from agents.ppo import normalization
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
          mirror_lib.mirror_observation(mirror_maps, batch.observation),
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


def _global_norm(tree):
  return jnp.sqrt(sum(jnp.sum(x ** 2) for x in jax.tree.leaves(tree)))


def _cosine(a, b):
  dot = sum(jnp.sum(x * y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))
  return dot / jnp.maximum(_global_norm(a) * _global_norm(b), 1e-30)


def make_gradient(loss_fn, per_minibatch: int):
  """Returns grad(params, minibatch, normalizer) -> (grads, metrics).

  The minibatch's sequences are split in two halves whose gradients are
  taken apart (one vmapped call: the same work as one) and averaged,
  weighted by their valid steps, which is exactly the whole minibatch's
  gradient since every loss term is a mean over valid steps. The cosine of
  the halves' actor gradients is the signal read: near 0, the actor's update
  is noise; near 1, every half of the data asks for the same step.
  """
  value_and_grad = jax.value_and_grad(loss_fn, has_aux=True)
  if per_minibatch < 2 or per_minibatch % 2:
    def whole(params, minibatch, normalizer):
      (_, metrics), grads = value_and_grad(params, minibatch, normalizer)
      return grads, dict(metrics, grad_cosine=jnp.nan)
    return whole

  def halves(params, minibatch, normalizer):
    split = jax.tree.map(lambda x: x.reshape((2, x.shape[0] // 2) + x.shape[1:]),
                         minibatch)
    (_, metrics), grads = jax.vmap(value_and_grad, in_axes=(None, 0, None))(
        params, split, normalizer)
    counts = metrics['valid_steps']
    weights = counts / jnp.maximum(jnp.sum(counts), 1.0)
    average = lambda x: jnp.tensordot(weights, x, axes=1)
    first, second = (jax.tree.map(lambda x, i=i: x[i], grads['actor']) for i in (0, 1))
    metrics = {k: (jnp.sum(v) if k == 'valid_steps' else average(v))
               for k, v in metrics.items()}
    metrics['grad_cosine'] = _cosine(first, second)
    return jax.tree.map(average, grads), metrics

  return halves


def make_policy_kl(networks: networks_lib.PPONetworks, config: config_lib.PPOConfig):
  """Returns kl(actor_params, batch, normalizer): the mean KL(old || new) of
  the policy over the batch's valid steps."""

  def kl(actor_params, batch: rollout_lib.Batch, normalizer):
    obs = normalization.normalize(batch.observation, normalizer,
                                  config.observation_clip)
    mean, log_std, _ = networks.actor_apply(
        actor_params, _time_major(obs), _time_major(batch.first),
        batch.initial_state['actor'])
    return losses.masked_mean(losses.gaussian_kl(
        batch.mean, batch.log_std, _time_major(mean), _time_major(log_std)),
        batch.mask)

  return kl


def _select(flag, new, old):
  return jax.tree.map(lambda n, o: jnp.where(flag, n, o), new, old)


def make_update(loss_fn, policy_kl, optimizer, config: config_lib.PPOConfig):
  """Returns the jitted update(state, batch, normalizer, key, train_actor,
  actor_lr_scale) -> (state, metrics).

  The KL early stop is a trust region: each minibatch first measures the KL
  of the parameters so far on its own (not yet trained on) data; past
  `target_kl` the step that crossed it is undone and the iteration's
  remaining steps become no-ops. The reported `approx_kl` is that of the
  final parameters over the whole rollout, i.e. what the iteration did;
  `minibatch_kl` is the mean of the pre-step measurements.
  """

  def minibatch_step(gradient, carry, minibatch):
    state, previous, stopped, normalizer, train_actor, lr_scale = carry
    grads, metrics = gradient(state.params, minibatch, normalizer)
    crossed = jnp.array(False)
    if config.target_kl is not None:
      crossed = jnp.logical_not(stopped) & (metrics['approx_kl'] > config.target_kl)
      state = _select(crossed, previous, state)
      stopped = stopped | crossed
    apply = jnp.logical_not(stopped) & (metrics['valid_steps'] > 0)
    updates, opt_state = optimizer.update(grads, state.opt_state, state.params)
    # Adam's step is linear in its rate: scaling the update is a rate change.
    updates = dict(updates, actor=jax.tree.map(lambda u: u * lr_scale, updates['actor']))
    params = optax.apply_updates(state.params, updates)
    # Critic warm-up: the actor's parameters and Adam state stay untouched.
    params = dict(params, actor=_select(train_actor, params['actor'], state.params['actor']))
    inner = dict(opt_state.inner_states)
    inner['actor'] = _select(train_actor, inner['actor'], state.opt_state.inner_states['actor'])
    opt_state = opt_state._replace(inner_states=inner)
    previous = _select(apply, state, previous)
    state = TrainingState(_select(apply, params, state.params),
                          _select(apply, opt_state, state.opt_state))
    metrics['actor_grad_norm'] = _global_norm(grads['actor'])
    metrics['critic_grad_norm'] = _global_norm(grads['critic'])
    metrics['grad_clipped'] = (metrics['actor_grad_norm'] > config.max_grad_norm
                               ).astype(jnp.float32)
    metrics['applied'] = apply.astype(jnp.float32)
    metrics['undone'] = crossed.astype(jnp.float32)
    return (state, previous, stopped, normalizer, train_actor, lr_scale), metrics

  def update(state, batch: rollout_lib.Batch, normalizer, key, train_actor=True,
             actor_lr_scale=1.0):
    if config.normalize_advantages:
      mean = losses.masked_mean(batch.advantage, batch.mask)
      std = jnp.sqrt(losses.masked_mean((batch.advantage - mean) ** 2,
                                        batch.mask))
      batch = batch._replace(advantage=(batch.advantage - mean) / (std + 1e-4))
    num_sequences = batch.mask.shape[0]
    per_minibatch = num_sequences // config.num_minibatches
    step = functools.partial(minibatch_step, make_gradient(loss_fn, per_minibatch))

    def epoch(carry, key):
      order = jax.random.permutation(key, num_sequences)
      minibatches = jax.tree.map(
          lambda x: x[order].reshape(
              (config.num_minibatches, per_minibatch) + x.shape[1:]), batch)
      return jax.lax.scan(step, carry, minibatches)

    keys = jax.random.split(key, config.num_epochs)
    carry = (state, state, jnp.array(False), normalizer, jnp.asarray(train_actor),
             jnp.asarray(actor_lr_scale, jnp.float32))
    carry, metrics = jax.lax.scan(epoch, carry, keys)
    state = carry[0]
    applied = metrics.pop('applied')
    undone = jnp.sum(metrics.pop('undone'))
    count = jnp.maximum(jnp.sum(applied), 1.0)
    # Means over the minibatches that stepped, of their pre-step values.
    summary = {k: jnp.nansum(v * applied) / count for k, v in metrics.items()}
    summary['minibatch_kl'] = summary.pop('approx_kl')
    summary['approx_kl'] = policy_kl(state.params['actor'], batch, normalizer)
    summary['updates_applied'] = jnp.sum(applied) - undone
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
    # Over the critic's privileged values as well: both networks read
    # normalised inputs.
    self._normalizer = normalization.RunningStatistics.create(
        networks.input_size)
    self._iteration = 0
    self._advantages = jax.jit(functools.partial(
        losses.generalized_advantages, gamma=config.discount,
        lam=config.gae_lambda))
    self._update = make_update(make_loss(networks, config, self._mirror_maps),
                               make_policy_kl(networks, config), self._optimizer,
                               config)
    self._actor_lr_scale = 1.0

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
                                        jnp.asarray(train_actor),
                                        jnp.asarray(self._actor_lr_scale, jnp.float32))
    metrics = {k: float(v) for k, v in metrics.items()}
    metrics['learning_rate'] = self._config.learning_rate * self._actor_lr_scale
    if train_actor:
      self._actor_lr_scale = adapt_learning_rate_scale(
          self._actor_lr_scale, metrics['approx_kl'], self._config)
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
            'iteration': np.asarray(self._iteration, np.int64),
            'actor_lr_scale': np.asarray(self._actor_lr_scale, np.float64)}

  def restore(self, state: dict) -> None:
    self._state = TrainingState(
        jax.tree.map(jnp.asarray, state['params']),
        jax.tree.map(jnp.asarray, state['opt_state']))
    self._normalizer.restore(state['normalizer'])
    self._iteration = int(state['iteration'])
    # Checkpoints written before the adaptive rate have none: a fixed rate.
    self._actor_lr_scale = float(state.get('actor_lr_scale', 1.0))


# Bounds of the adaptive actor learning rate, in absolute terms.
MIN_ADAPTIVE_LR, MAX_ADAPTIVE_LR = 1e-5, 1e-2


def adapt_learning_rate_scale(scale: float, kl: float,
                              config: config_lib.PPOConfig) -> float:
  """The next iteration's actor learning-rate multiplier (`adaptive_kl`)."""
  target = config.adaptive_kl
  if target is None or not np.isfinite(kl):
    return scale
  if kl > 2.0 * target:
    scale /= 1.5
  elif kl < 0.5 * target:
    scale *= 1.5
  low = MIN_ADAPTIVE_LR / config.learning_rate
  high = MAX_ADAPTIVE_LR / config.learning_rate
  return float(np.clip(scale, low, high))


def _explained_variance(batch: rollout_lib.Batch) -> float:
  """1 - Var(R - V) / Var(R) of the collection-time critic, over valid steps."""
  mask = np.asarray(batch.mask)
  target = np.asarray(batch.target)[mask]
  value = target - np.asarray(batch.advantage)[mask]
  variance = np.var(target)
  return float(1.0 - np.var(target - value) / variance) if variance > 0 else 0.0
