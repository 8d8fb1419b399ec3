"""The small interfaces everything in `agents` composes through (Acme's shape).

Re-implemented here rather than depending on dm-acme, whose last release
pulls in Reverb and TensorFlow. Batched actors take batched time steps: every
field of the `dm_env.TimeStep` gains a leading environment axis.
"""

import abc
from typing import Any, Sequence

import dm_env


class Actor(abc.ABC):
  """Interacts with an environment: picks actions and records what happened."""

  @abc.abstractmethod
  def select_action(self, observation) -> Any:
    """Returns the action(s) for the current observation(s)."""

  @abc.abstractmethod
  def observe_first(self, timestep: dm_env.TimeStep) -> None:
    """Records the first time step of an episode (or of a batch of them)."""

  @abc.abstractmethod
  def observe(self, action, next_timestep: dm_env.TimeStep) -> None:
    """Records the action taken and the time step it led to."""

  @abc.abstractmethod
  def update(self, wait: bool = False) -> None:
    """Brings the actor's variables up to date (and, for an agent, learns)."""


class VariableSource(abc.ABC):
  """Serves named variables (parameters, normaliser statistics) to actors."""

  @abc.abstractmethod
  def get_variables(self, names: Sequence[str]) -> list[Any]:
    """Returns the variables with the given names, in that order."""


class Saveable(abc.ABC):
  """An object whose state can be written out and restored exactly."""

  @abc.abstractmethod
  def save(self) -> Any:
    """Returns the state as a tree of numpy arrays."""

  @abc.abstractmethod
  def restore(self, state: Any) -> None:
    """Sets the state from a tree returned by `save`."""


class Learner(VariableSource, Saveable):
  """Improves variables from experience."""

  @abc.abstractmethod
  def step(self, *args, **kwargs) -> dict[str, float]:
    """Runs one learning step and returns its metrics."""


class Controller(abc.ABC):
  """A controller as protocols, evaluation and demos drive it: one dm_env
  time step at a time, no batching, no learning.

  Every part of a composed controller (a policy network, a skill switch, a
  feedback wrapper, a residual on its base) is one; `agents.controllers.composition`
  builds them from a directory's controller.json.
  """

  @abc.abstractmethod
  def reset(self) -> None:
    """Forgets the past: the next action starts an episode."""

  @abc.abstractmethod
  def act(self, timestep: dm_env.TimeStep) -> Any:
    """The action for this time step."""

  @property
  @abc.abstractmethod
  def observation_names(self) -> list:
    """The observations it reads, by name (a dict observation may hold more)."""

  @property
  def task_options(self) -> dict:
    """The task options those observations imply (`cassie_suite.load`'s,
    e.g. {'observe_velocity': True}); {} when the defaults give them."""
    return {}

  @property
  def task_name(self) -> str:
    """The cassie_suite task whose observations it reads."""
    return 'blind'

  @abc.abstractmethod
  def describe(self) -> dict:
    """What it is, as JSON data: its kind and its parts."""


class Wrapper(Controller):
  """A controller around others; `parts` are reset with it and what they
  read and need is what it reads and needs (the forwarding, written once)."""

  def __init__(self, *parts: Controller):
    self.parts = parts

  def reset(self) -> None:
    for part in self.parts:
      part.reset()

  @property
  def observation_names(self) -> list:
    return list(dict.fromkeys(n for p in self.parts for n in p.observation_names))

  @property
  def task_options(self) -> dict:
    options = {}
    for part in self.parts:
      for name, value in part.task_options.items():
        if name in options and options[name] != value:
          raise ValueError(f'parts of {type(self).__name__} need {name}={options[name]!r} '
                           f'and {name}={value!r}: they cannot run on one task')
        options[name] = value
    return options

  @property
  def task_name(self) -> str:
    return self.parts[0].task_name

  @property
  def deterministic(self) -> bool:
    return all(getattr(p, 'deterministic', True) for p in self.parts)
