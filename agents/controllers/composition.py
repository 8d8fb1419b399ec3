"""Controllers built from what a directory's controller.json says they are.

The only module that knows a controller directory's layout. controller.json:

    {"name": "blind", "description": "...", "root": NODE}

where NODE is one of (files relative to the directory, each with its sha256,
which `write_spec` fills in and `build` checks):

  {"kind": "network", "file": "checkpoint.npz"}
      a policy network written by `agents.train`;
  {"kind": "imported", "file": "network.npz", "observation_layout": [[name, size], ...],
   "adapter": {"inputs": [...]}, "action_offset": [...]}
      a network trained elsewhere, behind an input adapter from our named
      observations (`agents.controllers.imported`), its action shifted by the offset;
  {"kind": "stand_walk", "walk": NODE, "stand": NODE}
      a standing skill beside the walker (`agents.controllers.standing`);
  {"kind": "turn_walk", "straight": NODE, "turning": NODE}
      a turning skill beside the straight walker (`agents.controllers.turning`);
  {"kind": "heading_hold", "inner": NODE, "gains": {...}}
      the heading hold around a controller (`agents.controllers.heading_hold`);
  {"kind": "residual", "file": "checkpoint.npz", "base": {"controller": "../framework_blind"}}
      a residual network on a base, named explicitly: another controller
      directory (its checksum must be the one the residual was trained on)
      or, in place, a NODE (`agents.controllers.residual`);
  {"kind": "python", "entry": "package.module:factory", "args": {...}}
      an outside controller: factory(**args) returns an object with
      reset() and act(timestep).

`build` also takes a checkpoint file or a training run's directory (a bare
network, or a residual on the base its metadata records). Specs of every
kind (python:, scripted: too) are agents.controllers.specs'.
A controller's checksum (`checksum`) covers controller.json and the files
its composition names, not the rest of the directory (an evaluation report
beside them can be rewritten without changing what the controller is).
Base directories must not lead back to a directory that names them (a base
of "." or two residuals on each other): such a cycle is refused by name.
"""

import hashlib
import json
import os
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np

import agents
from agents.controllers import checkpoint
from agents.controllers import controller as controller_lib
from agents.controllers import heading_hold
from agents.controllers import imported
from agents.ppo import networks as networks_lib
from agents.ppo import normalization
from agents.controllers import residual
from agents.controllers import standing
from agents.controllers import turning

SPEC_NAME = 'controller.json'
KINDS = ('network', 'imported', 'stand_walk', 'turn_walk', 'heading_hold', 'residual',
         'python')
# The parts of each kind that are themselves nodes.
_CHILDREN = {'stand_walk': ('walk', 'stand'), 'turn_walk': ('straight', 'turning'),
             'heading_hold': ('inner',)}
_FILE_KINDS = ('network', 'imported', 'residual')


def spec_path(directory: str) -> str:
  return os.path.join(directory, SPEC_NAME)


def exists(path: str) -> bool:
  """Whether `path` is something `build` can read."""
  if os.path.isdir(path):
    return (os.path.isfile(spec_path(path))
            or os.path.isfile(os.path.join(path, agents.CHECKPOINT_NAME)))
  return os.path.isfile(path)


def _check_node(node, where: str) -> None:
  if not isinstance(node, dict) or node.get('kind') not in KINDS:
    raise checkpoint.CheckpointError(
        f'{where}: a part must be a dict with "kind" one of {list(KINDS)}, got {node!r}')
  kind = node['kind']
  if kind in _FILE_KINDS and not isinstance(node.get('file'), str):
    raise checkpoint.CheckpointError(f'{where}: a {kind} part needs "file"')
  for child in _CHILDREN.get(kind, ()):
    if child not in node:
      raise checkpoint.CheckpointError(f'{where}: a {kind} part needs "{child}"')
    _check_node(node[child], f'{where}/{child}')
  if kind == 'residual':
    base = node.get('base')
    if not isinstance(base, dict):
      raise checkpoint.CheckpointError(f'{where}: a residual needs "base"')
    if 'controller' not in base:
      _check_node(base, f'{where}/base')
  if kind == 'imported':
    for key in ('observation_layout', 'adapter'):
      if key not in node:
        raise checkpoint.CheckpointError(f'{where}: an imported network needs "{key}"')
  if kind == 'python' and not isinstance(node.get('entry'), str):
    raise checkpoint.CheckpointError(f'{where}: a python part needs "entry"')


def read_spec(directory: str) -> dict:
  """The controller.json of `directory`, checked for shape (not checksums)."""
  path = spec_path(directory)
  try:
    with open(path) as f:
      spec = json.load(f)
  except OSError as error:
    raise checkpoint.CheckpointError(f'{path}: cannot read it ({error})') from error
  except json.JSONDecodeError as error:
    raise checkpoint.CheckpointError(f'{path}: not valid JSON ({error})') from error
  if not isinstance(spec, dict) or 'root' not in spec:
    raise checkpoint.CheckpointError(f'{path}: needs a "root" part')
  _check_node(spec['root'], path)
  return spec


def iter_nodes(node):
  """Every node of a tree, depth first (bases named by directory excluded)."""
  yield node
  for child in _CHILDREN.get(node['kind'], ()):
    yield from iter_nodes(node[child])
  if node['kind'] == 'residual' and 'controller' not in node['base']:
    yield from iter_nodes(node['base'])


def _enter(directory: str, chain: tuple) -> tuple:
  """`chain` (the directories whose bases led here, real paths) and `directory`.

  Raises:
    CheckpointError: if `directory` is in `chain` already: the bases form a
      cycle, which would otherwise recurse until Python or the path gives up.
  """
  here = os.path.realpath(directory)
  if here in chain:
    loop = ' -> '.join(chain[chain.index(here):] + (here,))
    raise checkpoint.CheckpointError(
        f'{spec_path(chain[-1])}: its base controllers form a cycle: {loop}; a '
        'residual\'s base must be another controller, not one that leads back to it')
  return chain + (here,)


def _base_directories(directory: str, spec: dict) -> list:
  """The controller directories `spec` (read from `directory`) names as bases."""
  return [os.path.join(directory, node['base']['controller'])
          for node in iter_nodes(spec['root'])
          if node['kind'] == 'residual' and 'controller' in node['base']]


def check_bases(directory: str, _chain: tuple = ()) -> None:
  """Raises CheckpointError if the base controllers reachable from
  `directory` form a cycle (see `_enter`); reads controller.json files only."""
  chain = _enter(directory, _chain)
  for base in _base_directories(directory, read_spec(directory)):
    if os.path.isfile(spec_path(base)):
      check_bases(base, chain)


def write_spec(directory: str, spec: dict) -> dict:
  """Writes controller.json atomically, recording every named file's sha256
  (and a base directory's checksum); returns what was written."""
  spec = json.loads(json.dumps(spec))
  _check_node(spec.get('root'), spec_path(directory))
  for node in iter_nodes(spec['root']):
    if node['kind'] in _FILE_KINDS:
      node['sha256'] = checkpoint.file_sha256(os.path.join(directory, node['file']))
    if node['kind'] == 'residual' and 'controller' in node['base']:
      # Started from `directory`: a base that leads back to it is a cycle.
      node['base']['sha256'] = checksum(os.path.join(directory, node['base']['controller']),
                                        _chain=(os.path.realpath(directory),))
  path = spec_path(directory)
  with open(path + '.tmp', 'w') as f:
    json.dump(spec, f, indent=1)
    f.write('\n')
  os.replace(path + '.tmp', path)
  return spec


def files_of(directory: str, _chain: tuple = ()) -> dict:
  """{path relative to `directory`: sha256} of controller.json and every file
  its composition names (a base directory's files included).

  Raises:
    CheckpointError: for an unreadable spec or file, or bases in a cycle.
  """
  chain = _enter(directory, _chain)
  spec = read_spec(directory)
  files = {SPEC_NAME: checkpoint.file_sha256(spec_path(directory))}
  for node in iter_nodes(spec['root']):
    if node['kind'] in _FILE_KINDS:
      files[node['file']] = checkpoint.file_sha256(os.path.join(directory, node['file']))
    if node['kind'] == 'residual' and 'controller' in node['base']:
      base = node['base']['controller']
      for name, digest in files_of(os.path.join(directory, base), chain).items():
        files[os.path.normpath(os.path.join(base, name))] = digest
  return files


def checksum(path: str, _chain: tuple = ()) -> str:
  """What a controller is, as one sha256: of a file, its bytes; of a
  controller directory, its `files_of`; of a run directory, its checkpoint."""
  if os.path.isdir(path) and os.path.isfile(spec_path(path)):
    files = files_of(path, _chain)
    lines = ''.join(f'{name} {digest}\n' for name, digest in sorted(files.items()))
    return hashlib.sha256(lines.encode()).hexdigest()
  return checkpoint.file_sha256(controller_lib.resolve_checkpoint_path(path))


def _verified_file(directory: str, node: dict) -> str:
  path = os.path.join(directory, node['file'])
  got = checkpoint.file_sha256(path)
  if 'sha256' in node and got != node['sha256']:
    raise checkpoint.CheckpointError(
        f'{path} has sha256 {got}, but {spec_path(directory)} records {node["sha256"]}: '
        'the file was replaced; ship the controller again')
  return path


def imported_policy(directory: str, node: dict) -> controller_lib.Policy:
  """An imported network with its adapter folded in: an ordinary actor over
  the named observations of `node['observation_layout']`."""
  path = _verified_file(directory, node)
  source = controller_lib.load_policy(path)
  layout = [(str(n), int(s)) for n, s in node['observation_layout']]
  try:
    adapter = imported.InputAdapter.from_dict(node['adapter'])
    matrix, bias = adapter.affine(layout)
  except ValueError as error:
    raise checkpoint.CheckpointError(f'{spec_path(directory)}: {error}') from error
  if adapter.input_size != source.networks.observation_size:
    raise checkpoint.CheckpointError(
        f'{spec_path(directory)}: the adapter makes {adapter.input_size} inputs, '
        f'{path} takes {source.networks.observation_size}')
  offset = node.get('action_offset')
  params = imported.fold_adapter(jax.tree.map(np.asarray, source.params), matrix, bias,
                                 offset)
  size = sum(s for _, s in layout)
  networks = networks_lib.make_networks(size, source.networks.action_size, source.config)
  metadata = dict(source.metadata, observation_layout=[list(x) for x in layout],
                  observation_size=size, controller_task=node.get('task', 'blind'),
                  imported=path)
  identity = normalization.NormalizerParams(np.zeros(size, np.float32),
                                            np.ones(size, np.float32))
  return controller_lib.Policy(networks, jax.tree.map(jnp.asarray, params), identity,
                               source.config, metadata, path)


def python_controller(entry: str, args: Optional[dict] = None):
  """factory(**args) for an outside controller's `package.module:factory`."""
  factory = agents.import_entry(entry, 'an outside controller')
  controller = factory(**(args or {}))
  for method in ('reset', 'act'):
    if not callable(getattr(controller, method, None)):
      raise ValueError(f'outside controller {entry!r}: {factory!r} returned '
                       f'{controller!r}, which has no {method}()')
  return controller


def _build_node(node, directory, deterministic, seed):
  kind = node['kind']
  build_child = lambda child: _build_node(child, directory, deterministic, seed)
  if kind == 'network':
    policy = controller_lib.load_policy(_verified_file(directory, node))
    return controller_lib.NetworkController.from_policy(policy, deterministic, seed)
  if kind == 'imported':
    return controller_lib.NetworkController.from_policy(
        imported_policy(directory, node), deterministic, seed)
  if kind == 'stand_walk':
    return standing.StandWalkController(build_child(node['walk']), build_child(node['stand']))
  if kind == 'turn_walk':
    return turning.TurnWalkController(build_child(node['straight']),
                                      build_child(node['turning']))
  if kind == 'heading_hold':
    try:
      gains = heading_hold.Gains.from_dict(node.get('gains', {}))
    except (ValueError, TypeError) as error:
      raise checkpoint.CheckpointError(f'{spec_path(directory)}: {error}') from error
    return heading_hold.HeadingHoldController(build_child(node['inner']), gains)
  if kind == 'residual':
    path = _verified_file(directory, node)
    base = node['base']
    if 'controller' in base:
      base_path = os.path.normpath(os.path.join(directory, base['controller']))
      base_controller = _residual_base(path, base_path, deterministic, seed)
    else:
      base_controller = build_child(base)
    return _residual(path, base_controller, deterministic, seed)
  return python_controller(node['entry'], node.get('args'))


def _residual_base(residual_path, base_path, deterministic, seed):
  """The base a residual checkpoint was trained on, at `base_path`, verified."""
  metadata = checkpoint.read_metadata(residual_path)
  found = recorded_base(metadata, residual_path, base_path)
  return build(found, deterministic=True, seed=seed)


def _residual(path, base_controller, deterministic, seed):
  policy = controller_lib.load_policy(path)
  offset = residual.CommandOffset.from_dict(policy.metadata.get('command_offset'))
  action_size = int(policy.metadata['action_size']) - (offset is not None)
  try:
    return residual.ResidualController(
        base_controller, controller_lib.NetworkController.from_policy(policy, deterministic, seed),
        action_size, offset)
  except ValueError as error:
    raise checkpoint.CheckpointError(f'{path}: {error}') from error


def build(path: str, deterministic: bool = True, seed: int = 0,
          blind: Optional[str] = None):
  """The controller at `path` (see the module docstring for what it may be).

  Args:
    path: a controller directory, a checkpoint file or a run directory (a
      spec of any kind: agents.controllers.specs.build).
    deterministic: act with the mean action (a residual: its residual's).
    seed: the sampling seed when not deterministic.
    blind: for a run directory or checkpoint of a residual, where its base
      is if not where its metadata records it (the checksum must match).

  Raises:
    CheckpointError: naming the file that is missing, changed or unusable.
    ValueError: an outside controller that cannot be imported or built.
  """
  if os.path.isdir(path) and os.path.isfile(spec_path(path)):
    check_bases(path)  # before any part is read: a cycle would recurse for ever
    spec = read_spec(path)
    return _build_node(spec['root'], path, deterministic, seed)
  checkpoint_path = controller_lib.resolve_checkpoint_path(path)
  policy = controller_lib.load_policy(checkpoint_path)
  if 'blind' not in policy.metadata:
    return controller_lib.NetworkController.from_policy(policy, deterministic, seed)
  found = recorded_base(policy.metadata, checkpoint_path, blind)
  return _residual(checkpoint_path, build(found, seed=seed), deterministic, seed)


def base_policy(path: str) -> controller_lib.Policy:
  """The one network at `path`, to sit frozen under a residual in training.

  Raises CheckpointError when `path` is a composition of several parts (a
  skill switch, a feedback wrapper, a residual): those run step by step in
  Python, not inside the jitted acting step.
  """
  if os.path.isdir(path) and os.path.isfile(spec_path(path)):
    root = read_spec(path)['root']
    if root['kind'] == 'network':
      return controller_lib.load_policy(_verified_file(path, root))
    if root['kind'] == 'imported':
      return imported_policy(path, root)
    raise checkpoint.CheckpointError(
        f'{path}: its controller is a {root["kind"]} composition '
        f'({describe_spec(root)}), not one network; a residual trains on one '
        'network: name its checkpoint file for the bare network')
  return controller_lib.load_policy(controller_lib.resolve_checkpoint_path(path))


def describe_spec(node) -> str:
  """A one-line picture of a composition: 'heading_hold(turn_walk(...))'."""
  children = [describe_spec(node[c]) for c in _CHILDREN.get(node['kind'], ())]
  if node['kind'] == 'residual':
    base = node['base']
    children.append(base['controller'] if 'controller' in base else describe_spec(base))
  label = node.get('file') or node.get('entry') or ''
  inner = ', '.join(([label] if label else []) + children)
  return f'{node["kind"]}({inner})'


def load_frozen_base(path: str, layout, action_size: int,
                     command_offset: Optional[residual.CommandOffset] = None):
  """Loads a blind controller to sit under a residual on a task.

  Args:
    path: its checkpoint file, run directory, or a controller directory
      whose controller.json is one network.
    layout: the task's observation layout, {name: size} in order.
    action_size: the task's action size (at least the blind controller's).
    command_offset: the residual's extra output, offsetting one of the
      base's command inputs (which the base must observe).

  Raises:
    CheckpointError: naming the file, when it is missing, unreadable, not
      one network, or does not fit the task.
  """
  path = os.path.normpath(path)
  policy = base_policy(path)
  sha256 = checksum(path)
  base_layout = residual.blind_layout(policy.metadata, path)
  indices = residual.observation_indices(base_layout, layout, path)
  if policy.networks.action_size > action_size:
    raise checkpoint.CheckpointError(
        f'{path}: the blind controller has {policy.networks.action_size} '
        f'actions, the task only {action_size}')
  command_index = -1
  if command_offset is not None:
    base_names = [name for name, _ in base_layout]
    if command_offset.observation not in base_names:
      raise checkpoint.CheckpointError(
          f'{path}: the blind controller does not observe {command_offset.observation!r} '
          f'({base_names}), so no offset of it can reach it')
    command_index = command_offset.flat_index(layout)
  return residual.FrozenBlind(policy, path, sha256, indices, action_size,
                              command_offset, command_index)


def recorded_base(metadata: dict, source: str, override: Optional[str] = None) -> str:
  """The base (checkpoint or controller) a residual checkpoint sits on, verified.

  Args:
    metadata: the residual checkpoint's metadata.
    source: the residual checkpoint, for messages.
    override: where the blind checkpoint is now, instead of the recorded
      path (its checksum must still match).

  Returns:
    The base's path: the recorded path (relative to the current directory
    if relative), else the recorded absolute path.

  Raises:
    CheckpointError: the blind checkpoint is missing, or its checksum is not
      the recorded one; the message names the file(s).
  """
  record = metadata.get('blind') or {}
  if 'sha256' not in record or 'path' not in record:
    raise checkpoint.CheckpointError(
        f'{source}: metadata "blind" lacks path or sha256: {record!r}')
  candidates = ([override] if override else
                [record['path'], record.get('absolute_path', record['path'])])
  files = list(dict.fromkeys(os.path.normpath(c) for c in candidates))
  found = next((f for f in files if exists(f)), None)
  if found is None:
    raise checkpoint.CheckpointError(
        f'{source}: its blind controller is missing: no checkpoint or '
        f'controller at {" or ".join(files)} (sha256 {record["sha256"]}); say '
        'where it is with --blind or load_controller(..., blind=PATH)')
  sha256 = checksum(found)
  if sha256 != record['sha256']:
    raise checkpoint.CheckpointError(
        f'{source}: its blind controller {found} has changed: sha256 '
        f'{sha256}, the residual was trained on {record["sha256"]}')
  return found
