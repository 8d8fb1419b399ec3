"""Pieces the Ray tests send to Ray workers (not a test module).

Ray workers import this module by name, so it lives beside the tests and
the `ray_instance` fixture (conftest) puts this directory on their path.
"""
import os

from protocols.trials import controllers

# Set by the fixture for every worker: where `dies_once` leaves its mark.
MARKER_VARIABLE = "CASSIE_SUITE_TEST_DIES_ONCE"


class DiesOnce(controllers.ZeroController):
  """The zero controller, except that the first process to start a second
  trial with it kills itself (os._exit: no exception, no clean-up), once for
  all processes: the marker file says it has happened."""

  def __init__(self):
    super().__init__()
    self._trials = 0

  def reset(self):
    self._trials += 1
    marker = os.environ[MARKER_VARIABLE]
    if self._trials == 2 and not os.path.exists(marker):
      with open(marker, "w") as f:
        f.write(str(os.getpid()))
      os._exit(1)


def dies_once():
  return DiesOnce()
