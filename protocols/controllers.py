"""Which controllers a run tests, how they are named, checksummed and loaded.

A controller is named by a directory (a shipped or trained one, loaded with
agents.load_controller; its name is the directory's name), by
'python:package.module:factory' (an outside controller: factory() returns
an object with reset() and act(timestep); its name is the factory's), by
'scripted:NAME' (a controller written here, for tests and dry runs), or by
a checkpoint file 'PATH.npz' (a training snapshot: its name is its
controller's name, '@', and the file's stem, e.g. DIR/snapshots/262144.npz
is 'DIR@262144'; the controller is the directory above snapshots/, else the
file's own directory).
With none given, a run tests every controller directory in the shipped
controllers: $CASSIE_SUITE_CONTROLLERS if set, else the checkout's
controllers/ (an installed, non-editable package has no checkout: set the
variable to a copy of the repository's controllers/).
"""
import dataclasses
import hashlib
import os

import numpy as np

SCRIPTED_PREFIX = "scripted:"
PYTHON_PREFIX = "python:"
CHECKPOINT_SUFFIX = ".npz"
# agents.training.SNAPSHOT_DIR, not imported: naming must not pull in JAX.
SNAPSHOT_DIR = "snapshots"
CONTROLLERS_VARIABLE = "CASSIE_SUITE_CONTROLLERS"
_CHECKOUT_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                             "controllers")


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


SCRIPTED = {"zero": ZeroController}


@dataclasses.dataclass(frozen=True)
class ControllerRef:
  """A controller to test: its name, where it comes from, its checksum."""
  name: str
  source: str
  sha256: str


def checksum(source):
  """What a controller is, as a SHA-256: of a controller directory, the files
  its controller.json composes (agents.composition.checksum: an evaluation
  report rewritten beside them changes nothing); of any other directory, all
  its files (relative paths and contents, sorted); of a checkpoint file, its
  bytes; of a scripted or outside controller, its name."""
  digest = hashlib.sha256()
  if source.startswith((SCRIPTED_PREFIX, PYTHON_PREFIX)):
    digest.update(source.encode())
    return digest.hexdigest()
  if os.path.isfile(source):
    with open(source, "rb") as f:
      for block in iter(lambda: f.read(1 << 20), b""):
        digest.update(block)
    return digest.hexdigest()
  if os.path.isfile(os.path.join(source, "controller.json")):
    from agents import composition  # pylint: disable=import-outside-toplevel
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


def resolve(specs=None, default_dir=None):
  """ControllerRefs for `specs` (list of str), or for every controller
  directory (one with a controller.json) in `default_dir` (default:
  `shipped_dir()`) if none are given.

  Raises:
    ValueError: for a missing directory or checkpoint file, an unknown
      scripted controller, a repeated name, or no controllers at all.
  """
  if not specs:
    default_dir = default_dir or shipped_dir()
    if not os.path.isdir(default_dir):
      raise ValueError(f"no controllers given and no directory {default_dir}; pass "
                       f"--controllers DIR[,DIR...] or set {CONTROLLERS_VARIABLE}")
    specs = [os.path.join(default_dir, d) for d in sorted(os.listdir(default_dir))
             if os.path.isfile(os.path.join(default_dir, d, "controller.json"))]
    if not specs:
      raise ValueError(f"no controllers given and none shipped in {default_dir}; "
                       "pass --controllers DIR[,DIR...] or scripted:zero")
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
