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
