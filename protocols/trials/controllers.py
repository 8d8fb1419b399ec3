"""Which controllers a run tests, how they are named, checksummed and loaded.

A controller is named by a directory (a shipped or trained one, loaded with
agents.load_controller; its name is the directory's name), by
'python:package.module:factory' (an outside controller: factory() returns
an object with reset() and act(timestep); its name is the factory's), by
'scripted:NAME' (a controller written here, for tests and dry runs:
scripted:zero holds the standing PD targets and sags; scripted:stand stands
still with the shipped standing network, a refusal's fixture), or by
a checkpoint file 'PATH.npz' (a training snapshot: its name is its
controller's name, '@', and the file's stem, e.g. DIR/snapshots/262144.npz
is 'DIR@262144'; the controller is the directory above snapshots/, else the
file's own directory).
The shipped controllers are $CASSIE_SUITE_CONTROLLERS if set, else the
checkout's controllers/ (an installed, non-editable package has no
checkout: set the variable to a copy of the repository's controllers/).
`resolve` with no specs gives every controller directory there; with no
--controllers, protocols.run tests the study's comparison among them
(protocols.run.comparison).
"""
import dataclasses
import hashlib
import os

import numpy as np

import protocols

SCRIPTED_PREFIX = "scripted:"
PYTHON_PREFIX = "python:"
CHECKPOINT_SUFFIX = ".npz"
# agents.training.trainer.SNAPSHOT_DIR, not imported: naming must not pull in JAX.
SNAPSHOT_DIR = "snapshots"
CONTROLLERS_VARIABLE = "CASSIE_SUITE_CONTROLLERS"
_CHECKOUT_DIR = os.path.join(protocols.CHECKOUT_DIR, "controllers")


def shipped_dir():
  """Where the shipped controllers are (see the module docstring)."""
  return os.environ.get(CONTROLLERS_VARIABLE) or _CHECKOUT_DIR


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

  A refusal's fixture (outcomes.py). Holding the standing PD targets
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
# The file a scripted controller runs, if any: part of what it is (`checksum`).
SCRIPTED_FILES = {"stand": standing_network}


@dataclasses.dataclass(frozen=True)
class ControllerRef:
  """A controller to test: its name, where it comes from, its checksum."""
  name: str
  source: str
  sha256: str


def checksum(source):
  """What a controller is, as a SHA-256: of a controller directory, the files
  its controller.json composes (agents.controllers.composition.checksum: an evaluation
  report rewritten beside them changes nothing); of any other directory, all
  its files (relative paths and contents, sorted); of a checkpoint file, its
  bytes; of a scripted or outside controller, its name (and the bytes of
  the network a scripted one runs: SCRIPTED_FILES)."""
  digest = hashlib.sha256()
  if source.startswith((SCRIPTED_PREFIX, PYTHON_PREFIX)):
    digest.update(source.encode())
    runs = SCRIPTED_FILES.get(source[len(SCRIPTED_PREFIX):]) if source.startswith(
        SCRIPTED_PREFIX) else None
    if runs is not None:
      _add_file(digest, runs())
    return digest.hexdigest()
  if os.path.isfile(source):
    with open(source, "rb") as f:
      for block in iter(lambda: f.read(1 << 20), b""):
        digest.update(block)
    return digest.hexdigest()
  if os.path.isfile(os.path.join(source, "controller.json")):
    from agents.controllers import composition  # pylint: disable=import-outside-toplevel
    return composition.checksum(source)
  for root, dirs, files in os.walk(source):
    dirs.sort()
    dirs[:] = [d for d in dirs if not d.startswith(".") and d != "__pycache__"]
    for name in sorted(files):
      path = os.path.join(root, name)
      digest.update(os.path.relpath(path, source).encode() + b"\0")
      with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
          digest.update(block)
      digest.update(b"\0")
  return digest.hexdigest()


def _add_file(digest, path):
  """Feeds the bytes of file `path` (one a scripted controller runs) to `digest`.

  Raises:
    ValueError: if there is no such file.
  """
  if not os.path.isfile(path):
    raise ValueError(f"{path} is not there: the scripted controller runs it")
  with open(path, "rb") as f:
    for block in iter(lambda: f.read(1 << 20), b""):
      digest.update(block)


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
  """ControllerRefs for `specs` (list of str), or for every controller
  directory (one with a controller.json) in `default_dir` (default:
  `shipped_dir()`) if none are given.

  Raises:
    ValueError: for a missing directory or checkpoint file, an unknown
      scripted controller, a repeated name, or no controllers at all.
  """
  specs = specs or shipped_specs(default_dir)
  refs = []
  for spec in specs:
    if spec.startswith(SCRIPTED_PREFIX):
      name = spec[len(SCRIPTED_PREFIX):]
      if name not in SCRIPTED:
        raise ValueError(f"unknown scripted controller {spec!r}; "
                         f"allowed: {[SCRIPTED_PREFIX + n for n in SCRIPTED]}")
      refs.append(ControllerRef(spec, spec, checksum(spec)))
    elif spec.startswith(PYTHON_PREFIX):
      entry = spec[len(PYTHON_PREFIX):]
      if entry.count(":") != 1 or not all(entry.split(":")):
        raise ValueError(f"an outside controller is named python:package.module:factory, "
                         f"got {spec!r}")
      refs.append(ControllerRef(entry.split(":")[1], spec, checksum(spec)))
    elif spec.endswith(CHECKPOINT_SUFFIX) and not os.path.isdir(spec):
      path = os.path.abspath(spec)
      if not os.path.isfile(path):
        raise ValueError(f"checkpoint file {spec!r} does not exist")
      refs.append(ControllerRef(checkpoint_name(path), _recorded(path), checksum(path)))
    else:
      path = os.path.abspath(spec)
      if not os.path.isdir(path):
        raise ValueError(f"controller directory {spec!r} does not exist")
      refs.append(ControllerRef(os.path.basename(path.rstrip(os.sep)), _recorded(path),
                                checksum(path)))
  names = [r.name for r in refs]
  repeated = sorted({n for n in names if names.count(n) > 1})
  if repeated:
    raise ValueError(f"controller names must be unique, repeated: {repeated}")
  return refs


def _recorded(path):
  """A controller's path as results record it: relative to the working
  directory (runs start at the repository's root), so that no machine's
  absolute path is written into results that are committed."""
  return os.path.relpath(path)


def checkpoint_name(path):
  """A checkpoint file's controller name: CONTROLLER@STEM (see the module)."""
  path = os.path.abspath(path)
  stem = os.path.basename(path)[:-len(CHECKPOINT_SUFFIX)]
  owner = os.path.dirname(path)
  if os.path.basename(owner) == SNAPSHOT_DIR:
    owner = os.path.dirname(owner)
  return f"{os.path.basename(owner)}@{stem}"


def load(ref):
  """The controller object (reset(), act(timestep)) for a ControllerRef
  (a directory, checkpoint file or python: entry: agents.load_controller)."""
  if ref.source.startswith(SCRIPTED_PREFIX):
    return SCRIPTED[ref.source[len(SCRIPTED_PREFIX):]]()
  import agents  # pylint: disable=import-outside-toplevel
  return agents.load_controller(ref.source)


def task_name(controller):
  """The cassie_suite task whose observations the controller expects (its
  `task_name`: agents.core.Controller), else 'blind'."""
  return getattr(controller, "task_name", None) or "blind"


def task_options(controller):
  """The task options the controller must be run with (e.g. an observation
  it was trained to see: `cassie_suite.INTERFACE_OPTIONS`); {} if none."""
  return dict(getattr(controller, "task_options", None) or {})
