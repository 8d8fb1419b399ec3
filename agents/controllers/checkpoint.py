"""Checkpoints: a tree of numpy arrays plus JSON metadata in one .npz file.

One file, so one atomic `os.replace` publishes arrays and metadata together:
a crash mid-write leaves the previous checkpoint untouched (the new one is
written to a temporary file beside it first). Nothing is pickled; files are
read with `allow_pickle=False`. Trees are stored leaf by leaf under their
path ('params/actor/lstm_0/linear/w'); restoring into a template tree checks
that every path, shape and dtype matches, so a checkpoint from a different
network or optimiser is refused with the name of the first array that
differs.
"""

import datetime
import functools
import hashlib
import importlib.metadata
import io
import json
import os
import subprocess
import tempfile
import zipfile
from typing import Any, Optional

import jax
import numpy as np

FORMAT_VERSION = 1
_METADATA_KEY = '__metadata__'
_ARRAY_PREFIX = 'tree/'


class CheckpointError(ValueError):
  """A checkpoint file is missing, unreadable, or does not fit."""


def _leaf_key(path) -> str:
  return jax.tree_util.keystr(path, simple=True, separator='/')


def flatten_tree(tree) -> dict[str, np.ndarray]:
  """Maps 'a/b/c' paths to the tree's leaves as numpy arrays."""
  flat = {}
  for path, leaf in jax.tree_util.tree_flatten_with_path(tree)[0]:
    flat[_leaf_key(path)] = np.asarray(leaf)
  return flat


def unflatten_like(template, flat: dict[str, np.ndarray],
                   source: str = 'checkpoint'):
  """Rebuilds `template`'s structure from `flat`, checking every leaf.

  `template`'s leaves may be arrays or jax.ShapeDtypeStruct's (from
  `jax.eval_shape`): only their shapes and dtypes are read.
  """
  leaves_with_paths, treedef = jax.tree_util.tree_flatten_with_path(template)
  expected = {_leaf_key(p): jax.ShapeDtypeStruct(np.shape(leaf), np.dtype(leaf.dtype))
              for p, leaf in leaves_with_paths}
  missing = sorted(set(expected) - set(flat))
  extra = sorted(set(flat) - set(expected))
  if missing or extra:
    raise CheckpointError(
        f'{source}: arrays do not match this agent (missing {missing[:5]}, '
        f'unexpected {extra[:5]}); was it written with another network or '
        'optimiser configuration?')
  leaves = []
  for key, want in expected.items():
    got = flat[key]
    if got.shape != want.shape or got.dtype != want.dtype:
      raise CheckpointError(
          f'{source}: array {key!r} has shape {got.shape} and dtype '
          f'{got.dtype}, expected {want.shape} and {want.dtype}')
    leaves.append(got)
  return jax.tree_util.tree_unflatten(treedef, leaves)


@functools.lru_cache(maxsize=1)
def code_version() -> str:
  """Package version, plus the git commit when run from a checkout."""
  try:
    version = importlib.metadata.version('cassie-suite')
  except importlib.metadata.PackageNotFoundError:
    version = 'unknown'
  try:
    commit = subprocess.run(
        ['git', 'rev-parse', '--short', 'HEAD'], capture_output=True, text=True,
        timeout=5, cwd=os.path.dirname(os.path.abspath(__file__)), check=False)
    if commit.returncode == 0 and commit.stdout.strip():
      version += '+' + commit.stdout.strip()
  except (OSError, subprocess.SubprocessError):
    pass
  return version


def save(path: str, tree: Any, metadata: dict) -> None:
  """Writes `tree` and `metadata` to `path` atomically.

  `metadata` gains 'format_version', 'code_version' and 'date' (UTC, ISO).
  """
  metadata = dict(metadata, format_version=FORMAT_VERSION,
                  code_version=code_version(),
                  date=datetime.datetime.now(datetime.timezone.utc).isoformat(
                      timespec='seconds'))
  arrays = {_ARRAY_PREFIX + k: v for k, v in flatten_tree(tree).items()}
  arrays[_METADATA_KEY] = np.frombuffer(
      json.dumps(metadata, sort_keys=True).encode('utf-8'), np.uint8)
  directory = os.path.dirname(os.path.abspath(path))
  os.makedirs(directory, exist_ok=True)
  handle, temporary = tempfile.mkstemp(
      dir=directory, prefix='.' + os.path.basename(path) + '.', suffix='.tmp')
  try:
    with os.fdopen(handle, 'wb') as f:
      np.savez(f, **arrays)
      f.flush()
      os.fsync(f.fileno())
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(temporary, 0o666 & ~umask)  # mkstemp's 0600 would hide it.
    os.replace(temporary, path)
  except BaseException:
    if os.path.exists(temporary):
      os.remove(temporary)
    raise
  try:  # Make the rename itself durable.
    directory_fd = os.open(directory, os.O_RDONLY)
    try:
      os.fsync(directory_fd)
    finally:
      os.close(directory_fd)
  except OSError:
    pass


def _read(path: str) -> tuple[dict[str, np.ndarray], dict]:
  if not os.path.isfile(path):
    raise CheckpointError(f'{path}: no checkpoint file there')
  try:
    with open(path, 'rb') as f:
      content = f.read()
    with np.load(io.BytesIO(content), allow_pickle=False) as data:
      # Reading every member checks its CRC: corruption anywhere shows here.
      arrays = {name: data[name] for name in data.files}
  except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as error:
    raise CheckpointError(
        f'{path}: not a readable checkpoint (truncated or corrupt: '
        f'{type(error).__name__}: {error})') from error
  if _METADATA_KEY not in arrays:
    raise CheckpointError(
        f'{path}: no metadata inside; not an agents checkpoint')
  try:
    metadata = json.loads(arrays.pop(_METADATA_KEY).tobytes().decode('utf-8'))
  except (UnicodeDecodeError, json.JSONDecodeError) as error:
    raise CheckpointError(
        f'{path}: metadata is not valid JSON ({error})') from error
  version = metadata.get('format_version')
  if version != FORMAT_VERSION:
    raise CheckpointError(
        f'{path}: checkpoint format version {version!r}, this code reads '
        f'{FORMAT_VERSION}')
  flat = {k[len(_ARRAY_PREFIX):]: v for k, v in arrays.items()
          if k.startswith(_ARRAY_PREFIX)}
  return flat, metadata


def file_sha256(path: str) -> str:
  """The SHA-256 of a checkpoint file's bytes, as hex."""
  if not os.path.isfile(path):
    raise CheckpointError(f'{path}: no checkpoint file there')
  digest = hashlib.sha256()
  with open(path, 'rb') as f:
    for block in iter(lambda: f.read(1 << 20), b''):
      digest.update(block)
  return digest.hexdigest()


def read_metadata(path: str) -> dict:
  """The metadata of a checkpoint (the whole file is still verified)."""
  return _read(path)[1]


def load(path: str, template: Optional[Any] = None,
         expect: Optional[dict] = None) -> tuple[Any, dict]:
  """Reads a checkpoint.

  Args:
    path: the .npz file.
    template: a tree with the expected structure, shapes and dtypes; the
      result has its structure. Without it, a flat {path: array} dict.
    expect: metadata entries that must match (e.g. {'task': 'blind'}).

  Returns:
    (tree, metadata).

  Raises:
    CheckpointError: naming the file and what is wrong with it.
  """
  flat, metadata = _read(path)
  for key, value in (expect or {}).items():
    if metadata.get(key) != value:
      raise CheckpointError(
          f'{path}: metadata {key!r} is {metadata.get(key)!r}, expected '
          f'{value!r}')
  if template is None:
    return flat, metadata
  return unflatten_like(template, flat, source=path), metadata
