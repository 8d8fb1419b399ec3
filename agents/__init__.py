"""agents: the learner of cassie-suite (recurrent PPO, JAX/Haiku, Acme-style).

The package root stays light on purpose: environment worker processes import
`agents.training.vector_env` and must not pay for importing JAX. Heavier pieces load on
first use.
"""


import importlib

# The checkpoint a run directory holds (written by `agents.training.trainer`).
CHECKPOINT_NAME = 'checkpoint.npz'


def load_controller(path, deterministic=True, blind=None):
  """Builds the controller at `path` (`agents.controllers.specs.build`).

  Args:
    path: a controller spec (agents.controllers.specs, the one resolver):
      a controller directory (its controller.json says how its parts
      compose), a `.npz` checkpoint written by `agents.train`, a run
      directory holding `checkpoint.npz`, 'python:package.module:factory'
      for an outside controller, or 'scripted:zero' / 'scripted:stand'.
    deterministic: act with the policy's mean action (the default) or sample
      from the Gaussian policy (for a residual controller: its residual).
    blind: for a residual's checkpoint or run directory, where its base is,
      if not at the path its metadata records (the checksum must match).

  Returns:
    An `agents.core.Controller`: `reset()` and `act(timestep) -> action`,
    usable in a plain dm_env loop.
  """
  from agents.controllers import specs  # pylint: disable=g-import-not-at-top
  return specs.build(path, deterministic=deterministic, blind=blind)


def import_entry(entry, what='an entry point'):
  """The object a `package.module:name` string names: the one importer of
  the project's plug-ins (outside controllers, scene backends). Light, so
  worker processes can use it without JAX.

  Raises:
    ValueError: naming `what` when the string is malformed or the import
      or the attribute fails.
  """
  module_name, sep, attribute = str(entry).partition(':')
  if not sep or not module_name or not attribute:
    raise ValueError(f'{what} is named package.module:name, got {entry!r}')
  try:
    return getattr(importlib.import_module(module_name), attribute)
  except (ImportError, AttributeError) as error:
    raise ValueError(f'{what} {entry!r}: {error}') from error


__all__ = ['CHECKPOINT_NAME', 'import_entry', 'load_controller']
