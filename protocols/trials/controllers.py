"""Which controllers a run tests.

What a controller spec means (a directory, a run directory, a checkpoint
file, python:, scripted:), its name, its checksum and how it is built are
agents.controllers.specs' (the one resolver); the scripted controllers are
agents.controllers.scripted's. This module picks the controllers of a run:
every shipped one (`shipped_specs`), or the specs given, with names unique
(`resolve`), and reads a built controller's interface (`task_name`,
`task_options`). With no --controllers, protocols.run tests its default
comparison among the shipped ones (protocols.run.comparison).
"""
import os

from agents.controllers import specs as specs_lib
# The resolver's and the scripted controllers' names, as protocols' callers use them.
from agents.controllers.scripted import (  # pylint: disable=unused-import
    CONTROLLERS_VARIABLE, SCRIPTED, StandStill, ZeroController, shipped_dir, standing_network)
from agents.controllers.specs import (  # pylint: disable=unused-import
    CHECKPOINT_SUFFIX, PYTHON_PREFIX, SCRIPTED_PREFIX, SNAPSHOT_DIR, ControllerRef,
    checkpoint_name, checksum)


def shipped_specs(default_dir=None):
  """The controller directories (those with a controller.json) in
  `default_dir` (default: `shipped_dir()`), sorted by name.

  Raises:
    ValueError: if there is no such directory, or no controller in it.
  """
  default_dir = default_dir or shipped_dir()
  if not os.path.isdir(default_dir):
    raise ValueError(f"no controllers given and no directory {default_dir}; pass "
                     f"--controllers DIR[,DIR...] or set {CONTROLLERS_VARIABLE}")
  specs = [os.path.join(default_dir, d) for d in sorted(os.listdir(default_dir))
           if os.path.isfile(os.path.join(default_dir, d, "controller.json"))]
  if not specs:
    raise ValueError(f"no controllers given and none shipped in {default_dir}; "
                     "pass --controllers DIR[,DIR...] or scripted:zero")
  return specs


def resolve(specs=None, default_dir=None):
  """ControllerRefs for `specs` (list of str; agents.controllers.specs.resolve
  each), or for every controller directory (one with a controller.json) in
  `default_dir` (default: `shipped_dir()`) if none are given.

  Raises:
    ValueError: for a spec the resolver refuses, a repeated name, or no
      controllers at all.
  """
  refs = [specs_lib.resolve(spec) for spec in (specs or shipped_specs(default_dir))]
  names = [r.name for r in refs]
  repeated = sorted({n for n in names if names.count(n) > 1})
  if repeated:
    raise ValueError(f"controller names must be unique, repeated: {repeated}")
  return refs


def load(ref):
  """The controller object (reset(), act(timestep)) for a ControllerRef."""
  return specs_lib.build(ref.source)


def task_name(controller):
  """The cassie_suite task whose observations the controller expects (its
  `task_name`: agents.core.Controller), else 'blind'."""
  return getattr(controller, "task_name", None) or "blind"


def task_options(controller):
  """The task options the controller must be run with (e.g. an observation
  it was trained to see: `cassie_suite.INTERFACE_OPTIONS`); {} if none."""
  return dict(getattr(controller, "task_options", None) or {})
