"""What a controller spec names: the one resolver of controller specs.

A spec is one of
  - a controller directory (it holds controller.json; named by the directory);
  - a training run's directory (it holds checkpoint.npz; named by the directory);
  - a checkpoint file 'PATH.npz' (a training snapshot: named by its
    controller's name, '@' and the file's stem, e.g. DIR/snapshots/262144.npz
    is 'DIR@262144'; the controller is the directory above snapshots/, else
    the file's own directory);
  - 'python:package.module:factory', an outside controller: factory()
    returns an object with reset() and act(timestep); named by the factory;
  - 'scripted:NAME', a controller written here (agents.controllers.scripted).
`resolve` gives its ControllerRef (name, source as results record it,
checksum) and `build` the controller. One checksum rule (`checksum`): of a
controller directory, controller.json and the files it composes
(composition.checksum); of a run directory, its checkpoint; of a file, its
bytes; of an outside or scripted controller, its spec, and the bytes of the
network a scripted one runs. Naming and checksums import no JAX until a
controller directory is read.
"""
import dataclasses
import hashlib
import os

import agents
from agents.controllers import scripted

SCRIPTED_PREFIX = "scripted:"
PYTHON_PREFIX = "python:"
CHECKPOINT_SUFFIX = ".npz"
# agents.training.trainer.SNAPSHOT_DIR, not imported: naming must not pull in JAX.
SNAPSHOT_DIR = "snapshots"


@dataclasses.dataclass(frozen=True)
class ControllerRef:
  """A controller to test: its name, where it comes from, its checksum."""
  name: str
  source: str
  sha256: str


def resolve(spec):
  """The ControllerRef of one spec (see the module docstring).

  Raises:
    ValueError: for an unknown scripted controller, a malformed outside
      controller's name, or a missing directory or checkpoint file.
  """
  if spec.startswith(SCRIPTED_PREFIX):
    name = spec[len(SCRIPTED_PREFIX):]
    if name not in scripted.SCRIPTED:
      raise ValueError(f"unknown scripted controller {spec!r}; "
                       f"allowed: {[SCRIPTED_PREFIX + n for n in scripted.SCRIPTED]}")
    return ControllerRef(spec, spec, checksum(spec))
  if spec.startswith(PYTHON_PREFIX):
    entry = spec[len(PYTHON_PREFIX):]
    if entry.count(":") != 1 or not all(entry.split(":")):
      raise ValueError(f"an outside controller is named python:package.module:factory, "
                       f"got {spec!r}")
    return ControllerRef(entry.split(":")[1], spec, checksum(spec))
  path = os.path.abspath(spec)
  if spec.endswith(CHECKPOINT_SUFFIX) and not os.path.isdir(spec):
    if not os.path.isfile(path):
      raise ValueError(f"checkpoint file {spec!r} does not exist")
    return ControllerRef(checkpoint_name(path), _recorded(path), checksum(path))
  if not os.path.isdir(path):
    raise ValueError(f"controller directory {spec!r} does not exist")
  return ControllerRef(os.path.basename(path.rstrip(os.sep)), _recorded(path), checksum(path))


def checksum(source):
  """What a controller is, as a SHA-256 (the module docstring's one rule)."""
  if source.startswith((SCRIPTED_PREFIX, PYTHON_PREFIX)):
    digest = hashlib.sha256(source.encode())
    runs = (scripted.SCRIPTED_FILES.get(source[len(SCRIPTED_PREFIX):])
            if source.startswith(SCRIPTED_PREFIX) else None)
    if runs is not None:
      path = runs()
      if not os.path.isfile(path):
        raise ValueError(f"{path} is not there: the scripted controller runs it")
      with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
          digest.update(block)
    return digest.hexdigest()
  from agents.controllers import composition  # pylint: disable=import-outside-toplevel
  if os.path.isdir(source) and not composition.exists(source):
    raise ValueError(f"{source} holds neither a controller.json nor a "
                     f"{agents.CHECKPOINT_NAME}: it is no controller")
  return composition.checksum(source)


def build(source, deterministic=True, seed=0, blind=None):
  """The controller (reset(), act(timestep)) a spec or a ref's source names.

  Args: as `agents.controllers.composition.build`, which builds the paths;
    python: and scripted: specs are built here.
  """
  if source.startswith(SCRIPTED_PREFIX):
    name = source[len(SCRIPTED_PREFIX):]
    if name not in scripted.SCRIPTED:
      raise ValueError(f"unknown scripted controller {source!r}")
    return scripted.SCRIPTED[name]()
  from agents.controllers import composition  # pylint: disable=import-outside-toplevel
  if source.startswith(PYTHON_PREFIX):
    return composition.python_controller(source[len(PYTHON_PREFIX):])
  return composition.build(source, deterministic=deterministic, seed=seed, blind=blind)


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
