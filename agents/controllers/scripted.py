"""Controllers written here rather than trained: `scripted:NAME` specs.

scripted:zero holds the standing PD targets (and sags: a dry run's
controller); scripted:stand stands still with the shipped standing network
(a refusal's fixture). They are named, checksummed and built like any other
controller (agents.controllers.specs).
"""
import os

import numpy as np

# Where the shipped controllers are: $CASSIE_SUITE_CONTROLLERS if set, else the
# checkout's controllers/ (an installed, non-editable package has no checkout:
# set the variable to a copy of the repository's controllers/).
CONTROLLERS_VARIABLE = "CASSIE_SUITE_CONTROLLERS"
_CHECKOUT_CONTROLLERS = os.path.join(
    os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
    "controllers")


def shipped_dir():
  """The directory of the shipped controllers (see CONTROLLERS_VARIABLE)."""
  return os.environ.get(CONTROLLERS_VARIABLE) or _CHECKOUT_CONTROLLERS


class ZeroController:
  """Holds the standing pose: every PD target offset is zero."""

  task_name = "blind"

  def __init__(self, action_size=10):
    self._action = np.zeros(action_size)

  def reset(self):
    pass

  def act(self, timestep):
    del timestep
    return self._action.copy()


class StandStill:
  """Stands where it starts, whatever the command: the shipped blind
  controller's standing skill (agents.controllers.standing), shown a zero command.

  A refusal's fixture (protocols' outcomes). Holding the standing PD targets
  (ZeroController) does not stand: the robot sags and tips forward within
  1.5 s, with the joints held up to ten times stiffer too. The standing
  network does, wherever it is shown a zero command from an episode's start.
  Loading it needs JAX and the shipped controllers/blind/standing.
  """

  task_name = "blind"

  def __init__(self, network=None):
    """network: the controller shown the zero command (default: the
    shipped standing network, `standing_network`)."""
    if network is None:
      from agents.controllers import composition  # pylint: disable=import-outside-toplevel
      network = composition.build(standing_network())
    self._stand = network
    self.task_options = dict(network.task_options)

  def reset(self):
    self._stand.reset()

  def act(self, timestep):
    observation = dict(timestep.observation)
    observation["command"] = np.zeros_like(observation["command"])
    return self._stand.act(timestep._replace(observation=observation))


def standing_network():
  """The shipped blind controller's standing network (StandStill's)."""
  return os.path.join(shipped_dir(), "blind", "standing", "checkpoint.npz")


SCRIPTED = {"zero": ZeroController, "stand": StandStill}
# The file a scripted controller runs, if any: part of what it is (its checksum).
SCRIPTED_FILES = {"stand": standing_network}
