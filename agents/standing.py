"""A blind controller with a standing skill beside its walking policy.

The public Cassie framework trains standing as its own task (StandEnv)
apart from the clock-driven walk. Here the walking policy never learnt to
stand: it walks off at ~0.8 m/s on a zero command, and a million samples
of command training did not change that (BUILD_NOTES, stages 18 and 19).
An earlier stage of the same curriculum does stand (stage 1: 20 s, drift
2 cm), so a controller directory can carry that network as its standing
skill, and the controller picks one per episode:

- an episode that starts on a zero command stands, with the standing
  network, until the first non-zero command; the walking network then
  takes over, from a fresh LSTM state as at an episode's start, and keeps
  the episode;
- an episode that starts on any other command walks throughout: the
  standing network cannot catch a walking robot (it fell within 0.6 s in
  each of 4 tries of a switch at 5 s), so a zero command mid-walk is left
  to the walking network.

Layout: DIR/standing.json {"checkpoint": "standing/checkpoint.npz",
"sha256": ..., "source": ...} names the standing network's checkpoint,
relative to DIR; `attach` writes both. A walking policy shipped later that
sees more (e.g. the pelvis velocity) gets a standing network widened to
its observation by `fit_to_walker`, with zero weights on the new inputs, so
it stands exactly as before.
"""

import collections.abc
import json
import os
import shutil

import numpy as np

from agents import checkpoint
from agents import controller as controller_lib
from agents import new_inputs



class StandWalkController:
  """Stands on a zero command from an episode's start, else walks.

  Attributes:
    walk: the walking controller (its config and metadata are this one's).
    stand: the standing controller.
    mode: 'stand' or 'walk' in the current episode (None before its first step).
  """

  def __init__(self, walk, stand, manifest=None):
    if walk.task_options != stand.task_options:
      raise ValueError(f'the standing network runs with task options {stand.task_options}, '
                       f'the walking one with {walk.task_options}: they must agree')
    if walk.metadata.get('observation_layout') != stand.metadata.get('observation_layout'):
      raise ValueError('the standing and walking networks expect different observations')
    self.walk = walk
    self.stand = stand
    self._manifest = dict(manifest or {})
    self._command_slice = _command_slice(walk.metadata.get('observation_layout'))
    self.mode = None

  @property
  def config(self):
    return self.walk.config

  @property
  def metadata(self) -> dict:
    return dict(self.walk.metadata, standing=self._manifest)

  @property
  def deterministic(self) -> bool:
    return self.walk.deterministic

  @property
  def task_options(self) -> dict:
    return self.walk.task_options

  def reset(self) -> None:
    self.walk.reset()
    self.stand.reset()
    self.mode = None

  def _command(self, timestep):
    obs = timestep.observation
    if isinstance(obs, collections.abc.Mapping):
      return np.asarray(obs['command'])
    if self._command_slice is None:
      raise ValueError('a flat observation needs the observation layout in the metadata')
    return np.asarray(obs).reshape(-1)[self._command_slice]

  def act(self, timestep) -> np.ndarray:
    standing_command = not np.any(self._command(timestep))
    if self.mode is None or timestep.first():
      self.reset()
      self.mode = 'stand' if standing_command else 'walk'
    elif self.mode == 'stand' and not standing_command:
      self.walk.reset()  # it starts as at an episode's start: from rest, fresh state
      self.mode = 'walk'
    return (self.stand if self.mode == 'stand' else self.walk).act(timestep)


def _command_slice(layout):
  if not layout:
    return None
  start = 0
  for name, size in layout:
    if name == 'command':
      return slice(start, start + int(size))
    start += int(size)
  raise ValueError(f'observation layout {layout} has no command')


def _files(skill):
  """A skill's manifest and checkpoint, relative to the controller directory."""
  return f'{skill}.json', os.path.join(skill, 'checkpoint.npz')


def read_manifest(directory, skill='standing'):
  """A skill's manifest in a controller directory (DIR/<skill>.json naming
  DIR/<skill>/checkpoint.npz and its sha256), or None if it has none."""
  path = os.path.join(directory, _files(skill)[0])
  if not os.path.exists(path):
    return None
  try:
    with open(path) as f:
      manifest = json.load(f)
    target = os.path.join(directory, manifest['checkpoint'])
    want = manifest['sha256']
  except (OSError, ValueError, KeyError, TypeError) as error:
    raise checkpoint.CheckpointError(f'{path}: not a usable {skill} manifest ({error})') from error
  if not os.path.exists(target):
    raise checkpoint.CheckpointError(f'{path} names {target}, which does not exist')
  got = checkpoint.file_sha256(target)
  if got != want:
    raise checkpoint.CheckpointError(
        f'{target} has sha256 {got}, but {path} records {want}: the {skill} network was '
        f'replaced; attach it again (tools/ship_controller.py --{skill})')
  return dict(manifest, path=target)


def attach(directory, source, description='', skill='standing'):
  """Copies checkpoint `source` (file or run directory) into `directory` as
  its `skill` network and writes the manifest; returns the manifest."""
  if os.path.isdir(source):
    source = os.path.join(source, 'checkpoint.npz')
  metadata = checkpoint.read_metadata(source)  # a bad file fails here, named
  relative = _files(skill)[1]
  target = os.path.join(directory, relative)
  os.makedirs(os.path.dirname(target), exist_ok=True)
  shutil.copyfile(source, target + '.tmp')
  os.replace(target + '.tmp', target)
  manifest = {'checkpoint': relative, 'sha256': checkpoint.file_sha256(target),
              'source': os.path.dirname(source), 'samples': int(metadata.get('samples', 0)),
              'task_overrides': metadata.get('task_overrides'),
              'description': description}
  _write_manifest(directory, manifest, skill)
  return manifest


def _write_manifest(directory, manifest, skill='standing'):
  path = os.path.join(directory, _files(skill)[0])
  with open(path + '.tmp', 'w') as f:
    json.dump(manifest, f, indent=1)
  os.replace(path + '.tmp', path)


def fit_to_walker(directory, walker_metadata):
  """Makes the standing network of `directory` take the walking policy's
  observation (`new_inputs.widen_checkpoint`), if it does not already.

  Returns the names of the inputs added ([] if none, or no standing skill).
  Raises CheckpointError if the walking policy's observation lacks one of
  the standing network's (nothing is changed then).
  """
  manifest = read_manifest(directory)
  if manifest is None:
    return []
  path = manifest.pop('path')
  layout = walker_metadata.get('observation_layout')
  if checkpoint.read_metadata(path).get('observation_layout') == layout:
    return []
  added = new_inputs.widen_checkpoint(path, path + '.widened', layout,
                                      controller_lib.task_options_of(walker_metadata))
  before = manifest['sha256']
  os.replace(path + '.widened', path)
  manifest.update(sha256=checkpoint.file_sha256(path), widened_from={
      'sha256': before, 'added_inputs': added + list(
          (manifest.get('widened_from') or {}).get('added_inputs', []))})
  _write_manifest(directory, manifest)
  return added
