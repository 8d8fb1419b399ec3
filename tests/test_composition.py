"""Controllers built from controller.json (agents/controllers/composition.py), on toy networks."""
import collections
import json
import os

import dm_env
import jax
import numpy as np
import pytest

import agents
from agents.controllers import checkpoint
from agents.controllers import composition
from agents.controllers import heading_hold
from agents.ppo import networks as networks_lib
from agents.controllers import residual
from agents.controllers import standing
from agents.controllers import turning
from agents.ppo import config as config_lib

BLIND = [["command", 3], ["state", 2]]
VISUAL = [["command", 3], ["state", 2], ["height_map", 4]]


def toy_network(path, layout=BLIND, actions=3, seed=0, **metadata):
  """A checkpoint of a tiny random actor over `layout` (what composition reads)."""
  config = config_lib.PPOConfig(hidden_sizes=(4,), critic_hidden_sizes=(4,))
  size = sum(s for _, s in layout)
  params = networks_lib.make_networks(size, actions, config).init(jax.random.PRNGKey(seed))
  # A non-zero head, so that different networks act differently.
  params['actor']['mean']['w'] = np.asarray(
      jax.random.normal(jax.random.PRNGKey(seed + 1), (4, actions)))
  tree = {'params': params, 'normalizer': {'count': np.asarray(0.0), 'mean': np.zeros(size),
                                           'm2': np.zeros(size)}}
  os.makedirs(os.path.dirname(path), exist_ok=True)
  checkpoint.save(path, tree, dict({
      'task': 'blind', 'config': config.to_dict(), 'observation_size': size,
      'action_size': actions, 'observation_layout': layout}, **metadata))
  return path


def timestep(command=(0.8, 0.0, 0.0), first=True, velocity=True):
  obs = collections.OrderedDict([('command', np.array(command, float)),
                                 ('state', np.array([0.1, -0.2])),
                                 ('height_map', np.arange(4.0))])
  if velocity:
    obs['walker/heading_frame_velocity'] = np.array([0.8, 0.0, 0.0])
  return dm_env.restart(obs) if first else dm_env.transition(0.0, obs)


def network(name):
  return {'kind': 'network', 'file': name}


@pytest.fixture
def skills_dir(tmp_path):
  directory = str(tmp_path / 'skills')
  for seed, name in enumerate(('walk.npz', 'stand.npz', 'turn.npz')):
    toy_network(os.path.join(directory, name), seed=10 * seed)
  composition.write_spec(directory, {'name': 'skills', 'root': {
      'kind': 'heading_hold', 'gains': {'window_steps': 2},
      'inner': {'kind': 'turn_walk',
                'straight': {'kind': 'stand_walk', 'walk': network('walk.npz'),
                             'stand': network('stand.npz')},
                'turning': network('turn.npz')}}})
  return directory


@pytest.mark.slow
def test_parts_compose_in_the_order_the_spec_states(skills_dir):
  controller = agents.load_controller(skills_dir)
  assert isinstance(controller, heading_hold.HeadingHoldController)
  assert isinstance(controller.inner, turning.TurnWalkController)
  assert isinstance(controller.inner.straight, standing.StandWalkController)
  assert controller.gains.window_steps == 2
  described = controller.describe()
  assert described['inner']['straight']['stand']['file'].endswith('stand.npz')
  # The stack reads what its parts read, and the hold's velocity.
  assert controller.observation_names == ['command', 'state', 'walker/heading_frame_velocity']
  assert controller.task_options == {'observe_velocity': True}
  # Zero command from rest: the standing network acts; a turn: the turning one.
  walk = agents.load_controller(os.path.join(skills_dir, 'walk.npz'))
  stand = agents.load_controller(os.path.join(skills_dir, 'stand.npz'))
  turn = agents.load_controller(os.path.join(skills_dir, 'turn.npz'))
  for command, alone in (((0, 0, 0), stand), ((0, 0, 0.3), turn)):
    controller.reset()
    alone.reset()
    np.testing.assert_allclose(controller.act(timestep(command)), alone.act(timestep(command)))
  walk.reset()
  controller.reset()
  assert not np.allclose(walk.act(timestep((0, 0, 0.3))), turn.act(timestep((0, 0, 0.3))))


@pytest.mark.slow
def test_parts_that_need_contradicting_task_options_are_refused(tmp_path):
  directory = str(tmp_path / 'clash')
  toy_network(os.path.join(directory, 'a.npz'), task_overrides={'stand_gait': True})
  toy_network(os.path.join(directory, 'b.npz'), task_overrides={'stand_gait': False})
  composition.write_spec(directory, {'root': {
      'kind': 'turn_walk', 'straight': network('a.npz'), 'turning': network('b.npz')}})
  with pytest.raises(ValueError, match='stand_gait'):
    agents.load_controller(directory)


def test_a_replaced_part_is_refused_by_name(skills_dir):
  with open(os.path.join(skills_dir, 'turn.npz'), 'ab') as f:
    f.write(b'x')
  with pytest.raises(checkpoint.CheckpointError, match='turn.npz.*replaced'):
    agents.load_controller(skills_dir)


def test_the_checksum_covers_the_composed_files_only(skills_dir):
  before = composition.checksum(skills_dir)
  assert set(composition.files_of(skills_dir)) == {
      'controller.json', 'walk.npz', 'stand.npz', 'turn.npz'}
  with open(os.path.join(skills_dir, 'evaluation.json'), 'w') as f:
    f.write('{}')
  assert composition.checksum(skills_dir) == before
  spec = composition.read_spec(skills_dir)
  spec['root']['gains']['window_steps'] = 3
  composition.write_spec(skills_dir, spec)
  assert composition.checksum(skills_dir) != before


def test_bad_specs_are_named(tmp_path):
  directory = str(tmp_path / 'bad')
  os.makedirs(directory)
  for spec, message in (({'root': {'kind': 'dance'}}, 'kind'),
                        ({'root': {'kind': 'network'}}, 'needs "file"'),
                        ({'root': {'kind': 'turn_walk', 'straight': network('a')}}, 'turning'),
                        ({}, 'root')):
    with open(composition.spec_path(directory), 'w') as f:
      json.dump(spec, f)
    with pytest.raises(checkpoint.CheckpointError, match=message):
      agents.load_controller(directory)
  with open(composition.spec_path(directory), 'w') as f:
    f.write('{not json')
  with pytest.raises(checkpoint.CheckpointError, match='JSON'):
    agents.load_controller(directory)


def _residual_on(base_dir, tmp_path, name='visual'):
  directory = str(tmp_path / name)
  toy_network(os.path.join(directory, 'checkpoint.npz'), layout=VISUAL, actions=4, seed=5,
              blind={'path': base_dir, 'sha256': composition.checksum(base_dir)})
  composition.write_spec(directory, {'root': {
      'kind': 'residual', 'file': 'checkpoint.npz',
      'base': {'controller': os.path.relpath(base_dir, directory)}}})
  return directory


def test_a_residual_names_its_base_directory_and_adds_to_its_actions(tmp_path):
  base_dir = str(tmp_path / 'base')
  toy_network(os.path.join(base_dir, 'net.npz'))
  composition.write_spec(base_dir, {'root': network('net.npz')})
  directory = _residual_on(base_dir, tmp_path)
  controller = agents.load_controller(directory)
  assert isinstance(controller, residual.ResidualController)
  assert controller.describe()['base']['kind'] == 'network'
  base = agents.load_controller(base_dir)
  own = controller.residual  # the residual network alone
  expected = np.pad(base.act(timestep()), (0, 1)) + own.act(timestep())
  assert np.abs(own.act(timestep())).max() > 0.01  # a non-zero residual
  controller.reset()
  np.testing.assert_allclose(controller.act(timestep()), expected, rtol=1e-5)
  # The run's checkpoint alone, its base named: the same controller.
  alone = agents.load_controller(os.path.join(directory, 'checkpoint.npz'), blind=base_dir)
  np.testing.assert_allclose(alone.act(timestep()), expected, rtol=1e-5)
  # The base changed after the residual was trained on it: refused.
  toy_network(os.path.join(base_dir, 'net.npz'), seed=99)
  composition.write_spec(base_dir, {'root': network('net.npz')})
  with pytest.raises(checkpoint.CheckpointError, match='has changed'):
    agents.load_controller(directory)


def test_a_residual_trains_only_on_one_network_not_a_stack(skills_dir, tmp_path):
  with pytest.raises(checkpoint.CheckpointError, match='heading_hold composition'):
    composition.base_policy(skills_dir)
  one = str(tmp_path / 'one')
  toy_network(os.path.join(one, 'net.npz'))
  composition.write_spec(one, {'root': network('net.npz')})
  assert composition.base_policy(one).metadata['observation_layout'] == BLIND
  # The bare network of a stack is named by its file.
  assert composition.base_policy(os.path.join(skills_dir, 'walk.npz')).path.endswith('walk.npz')


class Outside:
  """An outside controller, as a researcher would write it."""

  def __init__(self, value=0.5):
    self.value = value

  def reset(self):
    pass

  def act(self, timestep_):
    del timestep_
    return np.full(10, self.value)


def make_outside(value=0.5):
  return Outside(value)


def test_an_outside_controller_plugs_in_by_its_entry(tmp_path, monkeypatch):
  monkeypatch.syspath_prepend(os.path.dirname(__file__))
  controller = agents.load_controller('python:test_composition:make_outside')
  np.testing.assert_array_equal(controller.act(None), np.full(10, 0.5))
  directory = str(tmp_path / 'outside')
  os.makedirs(directory)
  composition.write_spec(directory, {'root': {
      'kind': 'python', 'entry': 'test_composition:make_outside', 'args': {'value': 2.0}}})
  np.testing.assert_array_equal(agents.load_controller(directory).act(None), np.full(10, 2.0))
  with pytest.raises(ValueError, match='package.module:name'):
    agents.load_controller('python:test_composition')
  with pytest.raises(ValueError, match='no_such_module'):
    agents.load_controller('python:no_such_module:f')
  with pytest.raises(ValueError, match='has no reset'):
    agents.load_controller('python:collections:OrderedDict')


def _residual_spec(directory, base):
  """A residual's controller.json naming `base`, written by hand (write_spec
  would checksum the base, which is what must detect the cycle)."""
  os.makedirs(directory, exist_ok=True)
  with open(os.path.join(directory, 'checkpoint.npz'), 'wb') as f:
    f.write(b'not read before the cycle is found')
  with open(composition.spec_path(directory), 'w') as f:
    json.dump({'root': {'kind': 'residual', 'file': 'checkpoint.npz',
                        'base': {'controller': base}}}, f)


def test_a_cycle_of_base_controllers_is_named_as_a_cycle(tmp_path):
  from protocols.trials import controllers  # pylint: disable=import-outside-toplevel
  itself = str(tmp_path / 'itself')
  _residual_spec(itself, '.')
  a, b = str(tmp_path / 'a'), str(tmp_path / 'b')
  _residual_spec(a, '../b')
  _residual_spec(b, '../a')
  for directory in (itself, a, b):
    for load in (agents.load_controller, composition.checksum, controllers.checksum,
                 lambda d: controllers.resolve([d])):
      with pytest.raises(checkpoint.CheckpointError, match='cycle') as error:
        load(directory)
      message = str(error.value)
      assert len(message) < 600, message  # names the directories, not a runaway path
  with pytest.raises(checkpoint.CheckpointError, match=r'cycle: .*a -> .*b -> .*a'):
    composition.checksum(a)
  # Writing a spec whose base leads back to it is refused the same way.
  spec = {'root': {'kind': 'residual', 'file': 'checkpoint.npz', 'base': {'controller': '.'}}}
  with pytest.raises(checkpoint.CheckpointError, match='cycle'):
    composition.write_spec(itself, spec)


def test_one_importer_names_what_it_could_not_import():
  import os.path  # pylint: disable=import-outside-toplevel
  assert agents.import_entry('os.path:join') is os.path.join
  with pytest.raises(ValueError, match='a scene backend is named package.module:name'):
    agents.import_entry('os.path', 'a scene backend')
  with pytest.raises(ValueError, match="an outside controller 'os.path:nothing'"):
    agents.import_entry('os.path:nothing', 'an outside controller')
  with pytest.raises(ValueError, match='no_such_module'):
    agents.import_entry('no_such_module:make')
