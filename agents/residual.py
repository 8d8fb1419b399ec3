"""The residual visual controller: a frozen blind controller plus a residual.

The study's visual controller sits on the blind one. An ordinary actor (the
LSTM of `networks`, its last layer initialised to zero) sees the whole
observation, the blind controller's values and the height map, and outputs
residual PD targets and the two clock actions; the environment receives

    blind mean action (its PD targets, zero-padded) + residual.

The blind controller is read from a checkpoint and frozen: its parameters
and normaliser go to the jitted acting step as arguments and never reach an
optimiser. It sees the values of its own observation layout, picked out of
the task's observation by name.

Where the blind mean is computed: in acting, in the same jitted call as the
residual (`ppo.acting`), with its LSTM state carried beside the residual's
and zeroed by the same FIRST flags. The learner never needs it. The rollout
records the residual's action, mean and log-probability: a Gaussian over
the environment's action with mean blind + residual mean is the residual's
Gaussian shifted by the blind mean, so the shift cancels from every ratio,
KL and gradient. Recomputing it in the learner under stop_gradient would give
the same numbers while running the blind LSTM over every minibatch of every
epoch and storing its state at every chunk start. The mirror loss, likewise,
is the residual's: the part being learnt (the blind controller was trained
with its own).

A residual run's checkpoints record the blind controller in their metadata
('blind': the path as given, its absolute path, and the SHA-256 of the
checkpoint file); `agents.load_controller` rebuilds the composition from
that and refuses a blind checkpoint that is missing or has changed.
"""

import collections
import dataclasses
import os
from typing import Mapping, Optional, Sequence

import dm_env
import jax.numpy as jnp
import numpy as np

from agents import checkpoint
from agents import controller as controller_lib
from agents import normalization
from agents import observations


def observation_indices(names_and_sizes: Sequence, layout: Mapping[str, int],
                        source: str) -> np.ndarray:
  """Where the named parts of an observation lie in a task's flat one.

  Args:
    names_and_sizes: (name, size) pairs of the blind controller's
      observation, in its order.
    layout: the task's observation layout, {name: size} in order.
    source: the blind checkpoint, for messages.

  Returns:
    Indices into the task's flat observation, in the blind order.

  Raises:
    CheckpointError: a name the task lacks, or one of another size.
  """
  offsets, start = {}, 0
  for name, size in layout.items():
    offsets[name] = (start, int(size))
    start += int(size)
  parts = []
  for name, size in names_and_sizes:
    if offsets.get(name, (0, None))[1] != int(size):
      raise checkpoint.CheckpointError(
          f'{source}: the blind controller observes {name!r} ({size} values), '
          f'which the task observation {dict(layout)} lacks')
    parts.append(np.arange(offsets[name][0], offsets[name][0] + int(size)))
  return np.concatenate(parts).astype(np.int32)


def _blind_layout(metadata: dict, source: str) -> list:
  layout = metadata.get('observation_layout')
  if not layout:
    raise checkpoint.CheckpointError(
        f'{source}: no observation_layout in its metadata; a blind controller '
        'must say which observations it reads')
  if 'blind' in metadata:
    raise checkpoint.CheckpointError(
        f'{source}: is itself a residual controller, not a blind one')
  return [(name, int(size)) for name, size in layout]


@dataclasses.dataclass(frozen=True, eq=False)
class FrozenBlind:
  """A blind controller as the frozen base of a residual controller.

  Attributes:
    policy: its actor, parameters and normaliser.
    path: its checkpoint file, as given.
    sha256: the checksum of that file.
    indices: where its observation lies in the task's flat observation.
    action_size: the composition's action size: the blind controller's
      actions come first, the rest get 0.
  """
  policy: controller_lib.Policy
  path: str
  sha256: str
  indices: np.ndarray
  action_size: int

  @property
  def variables(self) -> dict:
    """What the jitted step takes as its `variables` argument."""
    return {'params': self.policy.params, 'normalizer': self.policy.normalizer}

  def initial_state(self, batch_size: int):
    return self.policy.networks.actor_initial_state(batch_size)

  def step(self, variables, observation, first, state):
    """The blind mean action on a batch of task observations.

    Args:
      variables: `self.variables`.
      observation: [N, D] raw flat observations of the task.
      first: [N] FIRST flags (the LSTM state is zeroed there).
      state: the blind LSTM state.

    Returns:
      ([N, action_size] zero-padded mean action, new state).
    """
    obs = normalization.normalize(observation[..., self.indices],
                                  variables['normalizer'],
                                  self.policy.config.observation_clip)
    mean, _, state = self.policy.networks.actor_apply(
        variables['params'], obs[None], first[None], state)
    padding = self.action_size - mean.shape[-1]
    return jnp.pad(mean[0], ((0, 0), (0, padding))), state

  def record(self) -> dict:
    """What a residual checkpoint's metadata keeps of it ('blind')."""
    return {'path': self.path, 'absolute_path': os.path.abspath(self.path),
            'sha256': self.sha256}


def load_blind(path: str, layout: Mapping[str, int],
               action_size: int) -> FrozenBlind:
  """Loads a blind controller to sit under a residual on a task.

  Args:
    path: its checkpoint file or run directory.
    layout: the task's observation layout, {name: size} in order.
    action_size: the task's action size (at least the blind controller's).

  Raises:
    CheckpointError: naming the file, when it is missing, unreadable or does
      not fit the task.
  """
  path = os.path.normpath(controller_lib.resolve_checkpoint_path(path))
  sha256 = checkpoint.file_sha256(path)
  policy = controller_lib.load_policy(path)
  indices = observation_indices(_blind_layout(policy.metadata, path), layout,
                                path)
  if policy.networks.action_size > action_size:
    raise checkpoint.CheckpointError(
        f'{path}: the blind controller has {policy.networks.action_size} '
        f'actions, the task only {action_size}')
  return FrozenBlind(policy, path, sha256, indices, action_size)


def recorded_blind(metadata: dict, source: str,
                   override: Optional[str] = None) -> str:
  """The blind checkpoint file a residual checkpoint sits on, verified.

  Args:
    metadata: the residual checkpoint's metadata.
    source: the residual checkpoint, for messages.
    override: where the blind checkpoint is now, instead of the recorded
      path (its checksum must still match).

  Returns:
    The blind checkpoint file: the recorded path (relative to the current
    directory if relative), else the recorded absolute path.

  Raises:
    CheckpointError: the blind checkpoint is missing, or its checksum is not
      the recorded one; the message names the file(s).
  """
  record = metadata.get('blind') or {}
  if 'sha256' not in record or 'path' not in record:
    raise checkpoint.CheckpointError(
        f'{source}: metadata "blind" lacks path or sha256: {record!r}')
  candidates = ([override] if override else
                [record['path'], record.get('absolute_path', record['path'])])
  files = list(dict.fromkeys(
      os.path.normpath(controller_lib.resolve_checkpoint_path(c))
      for c in candidates))
  found = next((f for f in files if os.path.isfile(f)), None)
  if found is None:
    raise checkpoint.CheckpointError(
        f'{source}: its blind controller is missing: no checkpoint file at '
        f'{" or ".join(files)} (sha256 {record["sha256"]}); say where it is '
        'with --blind or load_controller(..., blind=PATH)')
  sha256 = checkpoint.file_sha256(found)
  if sha256 != record['sha256']:
    raise checkpoint.CheckpointError(
        f'{source}: its blind controller {found} has changed: sha256 '
        f'{sha256}, the residual was trained on {record["sha256"]}')
  return found


class ResidualController:
  """What a residual checkpoint stands for: act = blind + residual.

  Both LSTM states are zeroed together, by `reset()` or at a FIRST step.
  The blind controller acts with its mean on the values of its own
  observation names; `deterministic` applies to the residual.
  """

  def __init__(self, blind: controller_lib.Controller,
               residual: controller_lib.Controller, indices: np.ndarray):
    self.blind = blind
    self.residual = residual
    self._names = [name for name, _ in blind.metadata['observation_layout']]
    self._indices = indices
    self._padding = (int(residual.metadata['action_size'])
                     - int(blind.metadata['action_size']))

  @property
  def config(self):
    return self.residual.config

  @property
  def metadata(self) -> dict:
    return self.residual.metadata

  @property
  def deterministic(self) -> bool:
    return self.residual.deterministic

  @property
  def task_options(self) -> dict:
    return {**self.blind.task_options, **self.residual.task_options}

  def reset(self) -> None:
    self.blind.reset()
    self.residual.reset()

  def blind_timestep(self, timestep: dm_env.TimeStep) -> dm_env.TimeStep:
    """The time step as the blind controller sees it (its names only)."""
    obs = timestep.observation
    if isinstance(obs, Mapping):
      obs = collections.OrderedDict((name, obs[name]) for name in self._names)
    else:
      obs = observations.flatten_observation(obs)[self._indices]
    return timestep._replace(observation=obs)

  def act(self, timestep: dm_env.TimeStep) -> np.ndarray:
    residual = self.residual.act(timestep)  # Checks the layout first.
    blind = self.blind.act(self.blind_timestep(timestep))
    # In float32, as the batched actor adds them.
    action = (np.pad(blind.astype(np.float32), (0, self._padding))
              + residual.astype(np.float32))
    return action.astype(np.float64)


def compose_controller(residual: controller_lib.Controller, source: str,
                       blind: Optional[str] = None) -> ResidualController:
  """The composition for a residual checkpoint's controller.

  Args:
    residual: the residual's own controller (its checkpoint's actor).
    source: the residual checkpoint file.
    blind: where the blind checkpoint is, if not where it was recorded.
  """
  blind_path = recorded_blind(residual.metadata, source, blind)
  blind_controller = controller_lib.load_controller(blind_path)
  layout = collections.OrderedDict(
      (name, int(size)) for name, size in residual.metadata[
          'observation_layout'])
  indices = observation_indices(
      _blind_layout(blind_controller.metadata, blind_path), layout,
      blind_path)
  return ResidualController(blind_controller, residual, indices)
