"""Which controllers a run tests, how they are named, checksummed and loaded.

A controller is named by a directory (a trained one, loaded with
agents.load_controller; its name is the directory's name) or by
'scripted:NAME' (a controller written here, for tests and dry runs).
With none given, a run tests every directory in the repository's
controllers/.
"""
import dataclasses
import hashlib
import os

import numpy as np

SCRIPTED_PREFIX = "scripted:"
DEFAULT_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                           "controllers")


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
  """SHA-256 over a directory's files (relative paths and contents, sorted),
  or over the spec of a scripted controller."""
  digest = hashlib.sha256()
  if source.startswith(SCRIPTED_PREFIX):
    digest.update(source.encode())
    return digest.hexdigest()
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


def resolve(specs=None, default_dir=DEFAULT_DIR):
  """ControllerRefs for `specs` (list of str), or for every controller in
  `default_dir` if none are given.

  Raises:
    ValueError: for a missing directory, an unknown scripted controller,
      a repeated name, or no controllers at all.
  """
  if not specs:
    if not os.path.isdir(default_dir):
      raise ValueError(f"no controllers given and no directory {default_dir}")
    specs = [os.path.join(default_dir, d) for d in sorted(os.listdir(default_dir))
             if os.path.isdir(os.path.join(default_dir, d)) and not d.startswith((".", "_"))]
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
    else:
      path = os.path.abspath(spec)
      if not os.path.isdir(path):
        raise ValueError(f"controller directory {spec!r} does not exist")
      refs.append(ControllerRef(os.path.basename(path.rstrip(os.sep)), path, checksum(path)))
  names = [r.name for r in refs]
  repeated = sorted({n for n in names if names.count(n) > 1})
  if repeated:
    raise ValueError(f"controller names must be unique, repeated: {repeated}")
  return refs


def load(ref):
  """The controller object (reset(), act(timestep)) for a ControllerRef."""
  if ref.source.startswith(SCRIPTED_PREFIX):
    return SCRIPTED[ref.source[len(SCRIPTED_PREFIX):]]()
  import agents  # pylint: disable=import-outside-toplevel
  return agents.load_controller(ref.source)


def task_name(controller):
  """The cassie_suite task whose observations the controller expects: the
  task it was trained on (agents' checkpoint metadata 'task'), else 'blind'."""
  metadata = getattr(controller, "metadata", None) or {}
  return getattr(controller, "task_name", None) or metadata.get("task") or "blind"


def task_options(controller):
  """The task options the controller must be run with (e.g. an observation
  it was trained to see: `cassie_suite.INTERFACE_OPTIONS`); {} if none."""
  return dict(getattr(controller, "task_options", None) or {})
