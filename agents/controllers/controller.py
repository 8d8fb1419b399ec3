"""A policy network as a controller (`agents.core.Controller`), and how a
checkpoint's actor is read.

This is how everything outside the learner (protocols, evaluation, demos)
drives a policy network: no batching, no critic, one dm_env time step at a
time. Compositions of networks are built by `agents.controllers.composition`.
"""

import collections
import os
from typing import Any, NamedTuple, Optional

import dm_env
import jax
import jax.numpy as jnp
import numpy as np

import agents
from agents.controllers import checkpoint
from agents import core
from agents.ppo import networks as networks_lib
from agents.ppo import normalization
from agents.controllers import observations
from agents.ppo import config as config_lib


class NetworkController(core.Controller):
  """Runs the actor network step by step, carrying its recurrent state.

  The state is zeroed by `reset()` and also whenever a FIRST time step
  arrives, so forgetting to call `reset()` between episodes does no harm.
  """

  def __init__(self, networks: networks_lib.PPONetworks, actor_params,
               normalizer: normalization.NormalizerParams,
               config: config_lib.PPOConfig, metadata: Optional[dict] = None,
               deterministic: bool = True, seed: int = 0, source: str = ''):
    self.config = config
    self.source = source
    self.metadata = dict(metadata or {})
    self.deterministic = deterministic
    self._networks = networks
    self._params = actor_params
    self._normalizer = normalizer
    self._layout = self.metadata.get('observation_layout')
    self._key = jax.random.PRNGKey(seed)
    self._step = jax.jit(self._policy_step, static_argnames='deterministic')
    self.reset()

  @classmethod
  def from_policy(cls, policy: 'Policy', deterministic: bool = True,
                  seed: int = 0) -> 'NetworkController':
    return cls(policy.networks, policy.params, policy.normalizer, policy.config,
               policy.metadata, deterministic, seed, policy.path)

  @property
  def task_options(self) -> dict:
    """The task options it must be run with (`cassie_suite.INTERFACE_OPTIONS`
    among those it was trained with), e.g. {'stand_gait': True}."""
    return task_options_of(self.metadata)

  @property
  def observation_names(self) -> list:
    return [name for name, _ in self._layout or []]

  @property
  def task_name(self) -> str:
    return self.metadata.get('controller_task') or self.metadata.get('task') or 'blind'

  def describe(self) -> dict:
    return {'kind': 'network', 'file': self.source,
            'observation_size': self._networks.observation_size,
            'action_size': self._networks.action_size,
            'samples': self.metadata.get('total_samples', self.metadata.get('samples'))}

  def _policy_step(self, params, observation, first, state, key,
                   deterministic):
    obs = normalization.normalize(observation, self._normalizer,
                                  self.config.observation_clip)
    mean, log_std, state = self._networks.actor_apply(
        params, obs[None, None], first[None, None], state)
    mean, log_std = mean[0, 0], log_std[0, 0]
    if deterministic:
      return mean, state
    return mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape), state

  def reset(self) -> None:
    """Forgets the past: the next action starts from a zero LSTM state."""
    self._state = self._networks.actor_initial_state(1)
    self._fresh = True

  def _own_observation(self, observation):
    """The values it was trained on, picked by name from a dict observation.

    A dict may hold more (e.g. the pelvis velocity a heading hold reads);
    one that lacks a name, or has it in another size, is refused.
    """
    if self._layout is None or not isinstance(observation, dict):
      return observation
    try:
      own = collections.OrderedDict((k, observation[k]) for k, _ in self._layout)
    except KeyError:
      own = None
    if own is None or any(int(np.size(own[k])) != int(v) for k, v in self._layout):
      got = [(k, int(np.size(v))) for k, v in observation.items()]
      want = [(k, int(v)) for k, v in self._layout]
      raise ValueError(
          f'observation layout {got} lacks part of the one the controller was '
          f'trained on {want}')
    return own

  def act(self, timestep: dm_env.TimeStep) -> np.ndarray:
    """The action for this time step (the mean action when deterministic)."""
    observation = observations.flatten_observation(
        self._own_observation(timestep.observation))
    if observation.shape != (self._networks.observation_size,):
      raise ValueError(
          f'observation has {observation.size} values, the controller expects '
          f'{self._networks.observation_size}')
    first = bool(timestep.first()) or self._fresh
    self._fresh = False
    if self.deterministic:
      key = self._key  # unused by the mean action: splitting would only cost time
    else:
      self._key, key = jax.random.split(self._key)
    # numpy in, not jnp.asarray: jit converts them itself, without a dispatch each.
    action, self._state = self._step(
        self._params, np.asarray(observation, np.float32), np.bool_(first),
        self._state, key, deterministic=self.deterministic)
    return np.asarray(action, np.float64)


def task_options_of(metadata: dict) -> dict:
  """The interface options among a checkpoint's recorded task overrides."""
  import cassie_suite  # pylint: disable=import-outside-toplevel
  overrides = metadata.get('task_overrides') or {}
  return {k: overrides[k] for k in cassie_suite.INTERFACE_OPTIONS if k in overrides}


def resolve_checkpoint_path(path: str) -> str:
  """A run directory stands for the checkpoint inside it."""
  if os.path.isdir(path):
    return os.path.join(path, agents.CHECKPOINT_NAME)
  return path


class Policy(NamedTuple):
  """A trained actor as a checkpoint holds it.

  Attributes:
    networks: the actor and critic functions (only the actor is used).
    params: the actor's parameters (jax arrays).
    normalizer: the observation normaliser it was trained with.
    config: its PPOConfig.
    metadata: the checkpoint's metadata.
    path: the checkpoint file.
  """
  networks: networks_lib.PPONetworks
  params: Any
  normalizer: normalization.NormalizerParams
  config: config_lib.PPOConfig
  metadata: dict
  path: str


def load_policy(path: str) -> Policy:
  """Reads the actor of a checkpoint written by `agents.train`."""
  path = resolve_checkpoint_path(path)
  flat, metadata = checkpoint.load(path)
  try:
    config = config_lib.PPOConfig.from_dict(metadata['config'])
    observation_size = int(metadata['observation_size'])
    action_size = int(metadata['action_size'])
  except (KeyError, TypeError, ValueError) as error:
    raise checkpoint.CheckpointError(
        f'{path}: metadata lacks a usable config/observation_size/action_size '
        f'({error})') from error
  networks = networks_lib.make_networks(observation_size, action_size, config)
  # Only the tree's shapes are needed: eval_shape traces `init` without
  # compiling its initialisers, which took ~9 s per network on 2 cores.
  template = jax.eval_shape(networks.init, jax.random.PRNGKey(0))['actor']
  actor_flat = {k[len('params/actor/'):]: v for k, v in flat.items()
                if k.startswith('params/actor/')}
  actor_params = checkpoint.unflatten_like(template, actor_flat, source=path)
  # An asymmetric critic's privileged values follow the actor's in the
  # statistics; the actor never reads them.
  privileged_size = int(metadata.get('privileged_size', 0))
  statistics = normalization.RunningStatistics.create(observation_size + privileged_size)
  try:
    statistics.restore(
        {k: flat['normalizer/' + k] for k in ('count', 'mean', 'm2')})
  except KeyError as error:
    raise checkpoint.CheckpointError(
        f'{path}: no observation normaliser statistics ({error})') from error
  if statistics.mean.shape != (observation_size + privileged_size,):
    raise checkpoint.CheckpointError(
        f'{path}: normaliser has {statistics.mean.shape} values, metadata says '
        f'{observation_size} + {privileged_size} privileged')
  statistics.mean = statistics.mean[:observation_size]
  statistics.m2 = statistics.m2[:observation_size]
  return Policy(networks, jax.tree.map(jnp.asarray, actor_params),
                statistics.params(config.normalize_observations), config,
                metadata, path)
