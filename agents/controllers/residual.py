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

The base is named explicitly: a checkpoint file (the bare network), or a
controller directory whose controller.json is one network (an imported one
included, its input adapter folded in: `agents.controllers.imported`). A stack of
skills or a feedback wrapper cannot be run inside the jitted acting step,
so a directory holding one is refused rather than silently reduced to its
first network. A residual run's checkpoints record the base in their
metadata ('blind': the path as given, its absolute path, and its checksum);
`agents.controllers.composition` loads the base (`load_frozen_base`), rebuilds a
controller from the record and refuses a base that is missing or has
changed (`recorded_base`).

A documented option beyond the study's action space (`CommandOffset`): one
more residual output that offsets one of the base's command inputs (its
forward speed), so that the residual can brake or launch the base itself.
The environment still receives 12 actions; the base sees the offset command,
the residual and its critic the task's own. A checkpoint trained so says so
in its metadata ('command_offset'), and the controller built from it acts
the same way.
"""

import collections
import dataclasses
from typing import Mapping, Optional, Sequence

import dm_env
import jax.numpy as jnp
import numpy as np

from agents.controllers import checkpoint
from agents.controllers import controller as controller_lib
from agents import core
from agents.ppo import normalization


def layout_offsets(layout: Mapping[str, int]) -> dict:
  """{name: (start, size)} of each named part of a flat observation."""
  offsets, start = {}, 0
  for name, size in layout.items():
    offsets[name] = (start, int(size))
    start += int(size)
  return offsets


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
  offsets = layout_offsets(layout)
  parts = []
  for name, size in names_and_sizes:
    if offsets.get(name, (0, None))[1] != int(size):
      raise checkpoint.CheckpointError(
          f'{source}: the blind controller observes {name!r} ({size} values), '
          f'which the task observation {dict(layout)} lacks')
    parts.append(np.arange(offsets[name][0], offsets[name][0] + int(size)))
  return np.concatenate(parts).astype(np.int32)


def blind_layout(metadata: dict, source: str) -> list:
  """The (name, size) pairs a base network reads; refuses a residual or none."""
  layout = metadata.get('observation_layout')
  if not layout:
    raise checkpoint.CheckpointError(
        f'{source}: no observation_layout in its metadata; a blind controller '
        'must say which observations it reads')
  if 'blind' in metadata:
    raise checkpoint.CheckpointError(
        f'{source}: is itself a residual controller, not a blind one')
  return [(name, int(size)) for name, size in layout]


@dataclasses.dataclass(frozen=True)
class CommandOffset:
  """The residual's extra output, the last one, as an offset of a base input.

  The base sees `observation[index] + limit * tanh(gain * a / limit)`: the
  offset is `gain * a` near 0 (a residual starting at zero starts as the
  base) and never more than `limit` either way, so that the base is never
  asked for a speed far outside what it was trained on. The gain sets how
  far the exploration noise and each update move the command: both move
  `a` by about as much as they move a PD-target residual (radians). A
  `down_limit` bounds the offsets below 0 on their own (the same curve with
  `down_limit` in place of `limit`, so its slope at 0 is still `gain`): a
  controller may slow the base's 0.8 m/s command to a standstill without
  being able to ask for 1.6 m/s.

  Attributes:
    observation: the named observation holding the command.
    index: which of its values (0: the forward speed).
    limit: the largest offset, in the command's units (m/s).
    gain: the offset per unit of output near 0.
    down_limit: the largest offset below 0 (None: `limit`).
  """
  observation: str = 'command'
  index: int = 0
  limit: float = 0.5
  gain: float = 1.0
  down_limit: Optional[float] = None

  def __post_init__(self):
    if not isinstance(self.observation, str) or not self.observation:
      raise ValueError(f'command offset: observation must be a name, got {self.observation!r}')
    if int(self.index) != self.index or self.index < 0:
      raise ValueError(f'command offset: index must be a non-negative integer, got {self.index!r}')
    for name in ('limit', 'gain', 'down_limit'):
      value = getattr(self, name)
      if value is None and name == 'down_limit':
        continue
      if not (np.isfinite(value) and value > 0):
        raise ValueError(f'command offset: {name} must be positive, got {value!r}')

  def offset(self, output, xp=jnp):
    """The offset the residual's last output `output` stands for."""
    if self.down_limit is None:
      return self.limit * xp.tanh(self.gain * output / self.limit)
    bound = xp.where(output < 0, self.down_limit, self.limit)
    return bound * xp.tanh(self.gain * output / bound)

  def flat_index(self, layout: Mapping[str, int]) -> int:
    """Where the offset input lies in a flat observation of `layout`."""
    offsets = layout_offsets(layout)
    if self.observation not in offsets:
      raise checkpoint.CheckpointError(
          f'command offset: the task observation {dict(layout)} has no {self.observation!r}')
    start, size = offsets[self.observation]
    if self.index >= size:
      raise checkpoint.CheckpointError(
          f'command offset: {self.observation!r} has {size} values, no index {self.index}')
    return start + int(self.index)

  def to_dict(self) -> dict:
    # No down_limit key where there is none: older records read the same.
    return {'observation': self.observation, 'index': int(self.index),
            'limit': float(self.limit), 'gain': float(self.gain),
            **({} if self.down_limit is None else {'down_limit': float(self.down_limit)})}

  @classmethod
  def from_dict(cls, spec: Optional[Mapping]) -> Optional['CommandOffset']:
    if spec is None:
      return None
    try:
      # A record without a gain is from before the gain existed: gain 1.
      down = spec.get('down_limit')
      return cls(str(spec['observation']), int(spec['index']), float(spec['limit']),
                 float(spec.get('gain', 1.0)), None if down is None else float(down))
    except (KeyError, TypeError, ValueError) as error:
      raise checkpoint.CheckpointError(
          f'command_offset {spec!r}: needs observation, index, limit ({error})') from None


def mirror_with_offset(maps, offset: CommandOffset, layout: Mapping[str, int]):
  """The task's mirror maps with the residual's extra output appended.

  The output mirrors as the input it offsets does in the task's observation
  map (the forward speed keeps its sign, a turn command would flip it).
  """
  if maps is None:
    return None
  index = offset.flat_index(layout)
  if int(maps.obs_perm[index]) != index:
    raise ValueError(f'command offset: the mirror map moves observation {index} '
                     f'to {int(maps.obs_perm[index])}; an offset needs an input '
                     'that mirrors onto itself')
  return dataclasses.replace(
      maps, act_perm=np.append(maps.act_perm, len(maps.act_perm)).astype(np.int32),
      act_sign=np.append(maps.act_sign, maps.obs_sign[index]).astype(np.float32))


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
    command_offset: the residual's extra output, if it has one.
    command_index: where that offset goes in the task's flat observation.
  """
  policy: controller_lib.Policy
  path: str
  sha256: str
  indices: np.ndarray
  action_size: int
  command_offset: Optional[CommandOffset] = None
  command_index: int = -1

  @property
  def residual_action_size(self) -> int:
    """The residual network's outputs: the task's actions, and the offset."""
    return self.action_size + (self.command_offset is not None)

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

  def act(self, variables, observation, first, state, residual_action):
    """What the environments receive: the residual plus the base's mean.

    Args:
      variables, observation, first, state: as `step`.
      residual_action: [N, residual_action_size] the residual's action.

    Returns:
      ([N, action_size] environment action, new base state).
    """
    if self.command_offset is not None:
      offset = self.command_offset.offset(residual_action[..., -1])
      observation = observation.at[..., self.command_index].add(offset)
      residual_action = residual_action[..., :-1]
    mean, state = self.step(variables, observation, first, state)
    return residual_action + mean, state

  def record(self) -> dict:
    """What a residual checkpoint's metadata keeps of it ('blind')."""
    # The path as given (relative to where training ran), never the
    # machine's absolute path: checkpoints are shipped and committed.
    return {'path': self.path, 'sha256': self.sha256}


class ResidualController(core.Wrapper):
  """What a residual checkpoint stands for: act = base + residual.

  Both are reset together, by `reset()` or at a FIRST step. The base acts
  with its mean on the values of its own observation names;
  `deterministic` applies to the residual.
  """

  def __init__(self, base: core.Controller,
               residual: controller_lib.NetworkController, action_size: int,
               command_offset: Optional[CommandOffset] = None):
    super().__init__(base, residual)
    self.task_options  # pylint: disable=pointless-statement  # refuses a conflict now
    self.base = base
    self.residual = residual
    self._action_size = int(action_size)
    self.command_offset = command_offset
    if command_offset is not None and command_offset.observation not in base.observation_names:
      raise ValueError(f'command offset: the base does not observe '
                       f'{command_offset.observation!r} ({base.observation_names})')

  @property
  def task_name(self) -> str:
    return self.residual.task_name

  @property
  def deterministic(self) -> bool:
    return self.residual.deterministic

  def describe(self) -> dict:
    described = {'kind': 'residual', 'residual': self.residual.describe(),
                 'base': self.base.describe()}
    if self.command_offset is not None:
      described['command_offset'] = self.command_offset.to_dict()
    return described

  def base_timestep(self, timestep: dm_env.TimeStep) -> dm_env.TimeStep:
    """The time step as the base sees it (its names only)."""
    obs = timestep.observation
    if not isinstance(obs, Mapping):
      raise ValueError('a residual controller needs a dict observation')
    return timestep._replace(observation=collections.OrderedDict(
        (name, obs[name]) for name in self.base.observation_names))

  def act(self, timestep: dm_env.TimeStep) -> np.ndarray:
    residual = self.residual.act(timestep)  # Checks the layout first.
    base_timestep = self.base_timestep(timestep)
    if self.command_offset is not None:
      # As the batched actor does it: in float32, on the raw observation.
      name, index = self.command_offset.observation, self.command_offset.index
      command = np.array(base_timestep.observation[name], np.float32)
      command[index] += self.command_offset.offset(np.float32(residual[-1]), np)
      base_timestep.observation[name] = command
      residual = residual[:-1]
    base = np.asarray(self.base.act(base_timestep), np.float32)
    # In float32, as the batched actor adds them.
    action = (np.pad(base, (0, self._action_size - base.shape[0]))
              + residual.astype(np.float32))
    return action.astype(np.float64)
