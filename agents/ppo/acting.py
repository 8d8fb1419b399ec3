"""The batched recurrent actor: one jitted policy call per control step.

It acts in N environments at once, carries the actor's and critic's LSTM
states (and, for the mirror loss, the actor's state on the mirrored
observation stream), and records a rollout of fixed length for the learner.
On a frozen blind controller (`agents.controllers.residual`) the same call also runs the
blind controller, carries its LSTM state, and sends blind + residual to the
environments while the rollout records the residual alone.
"""

from typing import Any, NamedTuple, Optional

import dm_env
import jax
import jax.numpy as jnp
import numpy as np

from agents import core
from agents.ppo import mirror as mirror_lib
from agents.ppo import networks as networks_lib
from agents.ppo import normalization
from agents.ppo import config as config_lib
from agents.ppo import losses
from agents.ppo import rollout as rollout_lib


class EnvRows(NamedTuple):
  """Where an actor's environments lie in the batch: rows start:stop of total."""
  start: int
  stop: int
  total: int


class PolicyOutput(NamedTuple):
  """One control step of the policy in every environment.

  Attributes:
    action: the sampled (or mean) action of the learnt Gaussian.
    mean: its mean.
    log_std: its log-std.
    log_prob: the log-probability of `action`.
    value: the critic's value.
    env_action: what the environments receive: `action`, plus the blind
      controller's mean action when there is one (`FrozenBlind.act`: a
      command-offset output goes to the blind controller, not here).
  """
  action: jnp.ndarray
  mean: jnp.ndarray
  log_std: jnp.ndarray
  log_prob: jnp.ndarray
  value: jnp.ndarray
  env_action: jnp.ndarray


def make_policy_step(networks: networks_lib.PPONetworks,
                     config: config_lib.PPOConfig,
                     mirror_maps: Optional[mirror_lib.MirrorMaps],
                     blind: Optional[Any] = None,
                     env_rows: Optional[EnvRows] = None):
  """Returns the jitted step(params, normalizer, obs [N,D], first [N], state,
  key, t, deterministic) -> (PolicyOutput, state).

  With a `blind` controller (`agents.controllers.residual.FrozenBlind`), `params` and
  `state` also hold its entry 'blind' (its variables and LSTM state). With
  `env_rows`, the N environments are rows start:stop of a batch of `total`
  and draw that batch's exploration noise for those rows, so that a batch
  collected in blocks (`agents.training.rollout_workers`) samples what one actor
  acting on the whole batch would.
  """

  def step(params, normalizer, observation, first, state, key, t,
           deterministic=False):
    obs = normalization.normalize(observation, normalizer,
                                  config.observation_clip)[None]
    first = first[None]
    mean, log_std, actor_state = networks.actor_apply(
        params['actor'], obs, first, state['actor'])
    value, critic_state = networks.critic_apply(
        params['critic'], obs, first, state['critic'])
    new_state = {'actor': actor_state, 'critic': critic_state}
    if 'mirror' in state:
      mirrored = normalization.normalize(
          mirror_lib.mirror_observation(mirror_maps, observation),
          normalizer, config.observation_clip)[None]
      _, _, new_state['mirror'] = networks.actor_apply(
          params['actor'], mirrored, first, state['mirror'])
    mean, log_std, value = mean[0], log_std[0], value[0]
    if deterministic:
      action = mean
    else:
      step_key = jax.random.fold_in(key, t)
      if env_rows is None:
        noise = jax.random.normal(step_key, mean.shape)
      else:
        noise = jax.random.normal(step_key, (env_rows.total,) + mean.shape[1:])
        noise = noise[env_rows.start:env_rows.stop]
      if 'noise' in state:
        noise = correlated_noise(config.noise_correlation, state['noise'], noise,
                                 first[0] | (t == 0))
        new_state['noise'] = noise
      action = mean + jnp.exp(log_std) * noise
    if deterministic and 'noise' in state:
      new_state['noise'] = state['noise']
    log_prob = losses.gaussian_log_prob(action, mean, log_std)
    env_action = action
    if blind is not None:
      env_action, new_state['blind'] = blind.act(
          params['blind'], observation, first[0], state['blind'], action)
    return (PolicyOutput(action, mean, log_std, log_prob, value, env_action),
            new_state)

  return jax.jit(step, static_argnames='deterministic')


def correlated_noise(rho, previous, fresh, restart):
  """One step of the AR(1) exploration noise (PPOConfig.noise_correlation):
  rho * previous + sqrt(1 - rho^2) * fresh, and `fresh` itself in the rows
  where `restart` (an episode's, or a rollout's, first step). Each step's
  noise is N(0, 1) when `fresh` is."""
  carried = rho * previous + jnp.sqrt(1.0 - rho * rho) * fresh
  return jnp.where(restart[:, None], fresh, carried)


class RolloutActor(core.Actor):
  """Acts in a batch of environments and records fixed-length rollouts.

  The recurrent state is reset where a time step is FIRST (inside the
  network, from the flag), so the actor itself never special-cases episode
  boundaries. A frozen `blind` controller's variables come from it, not from
  the variable source, and its LSTM state is carried with the others but
  never stored for the learner, which does not unroll it.
  """

  def __init__(self, networks: networks_lib.PPONetworks,
               config: config_lib.PPOConfig,
               variable_source: core.VariableSource, zero_state, num_envs: int,
               seed: int, mirror_maps: Optional[mirror_lib.MirrorMaps] = None,
               blind: Optional[Any] = None, env_rows: Optional[EnvRows] = None):
    self._config = config
    self._source = variable_source
    self._zero_state = zero_state
    self._num_envs = num_envs
    self._blind = blind
    self._base_key = jax.random.fold_in(jax.random.PRNGKey(seed), 1)
    if env_rows is not None and env_rows.stop - env_rows.start != num_envs:
      raise ValueError(f'{num_envs} environments for rows {env_rows}')
    self._step = make_policy_step(networks, config, mirror_maps, blind, env_rows)
    self._action_size = networks.action_size
    self._length = config.rollout_length
    self._store_states = config.sequence_mode == 'chunks'
    self._params = self._normalizer = None
    self._iteration = 0
    self._buffer = None
    self._t = 0
    self.update()

  def update(self, wait: bool = False) -> None:
    del wait  # Variables live in this process; pulling them is immediate.
    names = ['params', 'normalizer', 'iteration']
    self._params, self._normalizer, self._iteration = (
        self._source.get_variables(names))
    if self._blind is not None:
      self._params = dict(self._params, blind=self._blind.variables)

  @property
  def rollout_complete(self) -> bool:
    return self._buffer is not None and self._t == self._length

  def observe_first(self, timestep: dm_env.TimeStep) -> None:
    """Starts a rollout: every environment must be at a FIRST step."""
    self._state = self._zero_state(self._num_envs)
    if self._config.noise_correlation:
      # The AR(1) noise's last value, per environment; its first step restarts it.
      self._state['noise'] = jnp.zeros((self._num_envs, self._action_size), jnp.float32)
    if self._blind is not None:
      self._state['blind'] = self._blind.initial_state(self._num_envs)
    self._key = jax.random.fold_in(self._base_key, self._iteration)
    self._timestep = timestep
    self._t = 0
    self._buffer = _RolloutBuffer(self._length, self._num_envs,
                                  self._config.sequence_length,
                                  self._store_states)

  def _policy(self, observation):
    return self._step(self._params, self._normalizer,
                      jnp.asarray(observation),
                      jnp.asarray(self._timestep.first()), self._state,
                      self._key, self._t)

  def select_action(self, observation) -> np.ndarray:
    if self._t >= self._length:
      raise RuntimeError('rollout is full; call update() before acting on')
    if self._store_states and self._t % self._config.sequence_length == 0:
      # The learner unrolls the networks alone: not the base, not the noise.
      self._buffer.store_state(self._t, {
          k: v for k, v in self._state.items() if k not in ('blind', 'noise')})
    output, self._state = self._policy(observation)
    output = jax.tree.map(np.asarray, output)
    self._buffer.store_step(self._t, observation, self._timestep, output)
    return output.env_action

  def observe(self, action, next_timestep: dm_env.TimeStep) -> None:
    del action  # Recorded in select_action, with its log-probability.
    self._buffer.store_outcome(self._t, next_timestep)
    self._timestep = next_timestep
    self._t += 1

  def take_rollout(self) -> rollout_lib.Rollout:
    """Bootstraps from the last time step and hands the rollout over."""
    if not self.rollout_complete:
      raise RuntimeError(f'rollout has {self._t} of {self._length} steps')
    output, _ = self._policy(self._timestep.observation)
    rollout = self._buffer.finish(np.asarray(output.value))
    self._buffer = None
    return rollout


class _RolloutBuffer:
  """Preallocated numpy storage of one rollout."""

  def __init__(self, length, num_envs, sequence_length, store_states):
    self._length, self._num_envs = length, num_envs
    self._sequence_length = sequence_length
    self._arrays = None
    self._states = [] if store_states else None

  def store_state(self, t, state):
    del t
    self._states.append(jax.tree.map(np.asarray, state))

  def _allocate(self, observation, output):
    t, n = self._length, self._num_envs
    self._arrays = {
        'observation': np.zeros((t, n) + observation.shape[1:], np.float32),
        'first': np.zeros((t, n), bool),
        'last': np.zeros((t, n), bool),
        'action': np.zeros((t,) + output.action.shape, np.float32),
        'mean': np.zeros((t,) + output.mean.shape, np.float32),
        'log_std': np.zeros((t,) + output.log_std.shape, np.float32),
        'log_prob': np.zeros((t, n), np.float32),
        'value': np.zeros((t + 1, n), np.float32),
        'reward': np.zeros((t, n), np.float32),
        'discount': np.zeros((t, n), np.float32),
    }

  def store_step(self, t, observation, timestep, output):
    if self._arrays is None:
      self._allocate(np.asarray(observation), output)
    a = self._arrays
    a['observation'][t] = observation
    a['first'][t] = timestep.first()
    a['last'][t] = timestep.last()
    for name in ('action', 'mean', 'log_std', 'log_prob', 'value'):
      a[name][t] = getattr(output, name)

  def store_outcome(self, t, next_timestep):
    self._arrays['reward'][t] = next_timestep.reward
    self._arrays['discount'][t] = next_timestep.discount

  def finish(self, final_value) -> rollout_lib.Rollout:
    self._arrays['value'][self._length] = final_value
    chunk_states = None
    if self._states is not None:
      chunk_states = jax.tree.map(lambda *s: np.stack(s), *self._states)
    return rollout_lib.Rollout(chunk_states=chunk_states, **self._arrays)
