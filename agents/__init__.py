"""agents: the learner of cassie-suite (recurrent PPO, JAX/Haiku, Acme-style).

The package root stays light on purpose: environment worker processes import
`agents.vector_env` and must not pay for importing JAX. Heavier pieces load on
first use.
"""


# The checkpoint a run directory holds (written by `agents.training`).
CHECKPOINT_NAME = 'checkpoint.npz'


def load_controller(path, deterministic=True, blind=None):
  """Loads a trained controller from a checkpoint file or a run directory.

  Args:
    path: a `.npz` checkpoint written by `agents.train`, or a work directory
      holding `checkpoint.npz`.
    deterministic: act with the policy's mean action (the default) or sample
      from the Gaussian policy (for a residual controller: its residual).
    blind: for a residual controller, where its blind controller's
      checkpoint is, if not at the path its metadata records (the checksum
      must match either way).

  Returns:
    An `agents.controller.Controller` with `reset()` and
    `act(timestep) -> action`, usable in a plain dm_env loop; for a residual
    controller's checkpoint, the composition of its frozen blind controller
    and the residual (`agents.residual.ResidualController`).
  """
  from agents import controller  # pylint: disable=g-import-not-at-top
  return controller.load_controller(path, deterministic=deterministic,
                                    blind=blind)


__all__ = ['CHECKPOINT_NAME', 'load_controller']
