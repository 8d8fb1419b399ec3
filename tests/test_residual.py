"""The residual visual controller on a frozen blind controller (issue 7)."""

import functools
import os
import shutil
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import agents
from agents.controllers import checkpoint
from agents.training import environment_loop
from agents.ppo import mirror as mirror_lib
from agents.ppo import networks as networks_lib
from agents.ppo import normalization
from agents.controllers import observations
from agents.controllers import composition
from agents.controllers import residual
from agents import train
from agents.training import trainer
from agents.training import vector_env
from agents.ppo import acting
from agents.ppo import agent as agent_lib
from agents.ppo import config as config_lib

cassie_suite = pytest.importorskip('cassie_suite')

TINY = dict(num_envs=2, rollout_length=64, sequence_length=32,
            num_minibatches=1, num_epochs=1, hidden_sizes=(8,),
            critic_hidden_sizes=(8,))
TINY_ARGS = [a for k, v in TINY.items() for a in (
    '--set', f'{k}={",".join(map(str, v)) if isinstance(v, tuple) else v}')]
# Flat ground and 10-step episodes: several episode starts in 64 steps.
SHORT_VISUAL = functools.partial(cassie_suite.load, 'visual_standard',
                                 terrain='flat', time_limit=0.2)
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def visual_layout():
  env = SHORT_VISUAL()
  layout = observations.observation_layout(env.observation_spec())
  env.close()
  return layout


@pytest.fixture(scope='module')
def blind_path(tmp_path_factory):
  """A tiny blind controller: one iteration of training on `blind`."""
  workdir = str(tmp_path_factory.mktemp('blind'))
  trainer.train(functools.partial(cassie_suite.load, 'blind'), 'blind',
                 config_lib.PPOConfig(**TINY), workdir, 1, num_workers=0,
                 eval_episodes=0, show_progress=False, log=lambda _: None)
  return os.path.join(workdir, agents.CHECKPOINT_NAME)


@pytest.fixture(scope='module')
def residual_run(blind_path, tmp_path_factory):
  """`python -m agents.train --task visual_combined --blind COPY` (tiny)."""
  root = tmp_path_factory.mktemp('residual')
  blind_copy = str(root / 'blind' / agents.CHECKPOINT_NAME)
  os.makedirs(os.path.dirname(blind_copy))
  shutil.copy(blind_path, blind_copy)
  workdir = str(root / 'run')
  env = dict(os.environ, MUJOCO_GL='disable',
             PYTHONPATH=REPO + os.pathsep + os.environ.get('PYTHONPATH', ''))
  done = subprocess.run(
      [sys.executable, '-m', 'agents.train', '--task', 'visual_combined',
       '--blind', os.path.dirname(blind_copy), '--samples', '100',
       '--workdir', workdir, '--num-workers', '0', '--eval-episodes', '1',
       '--no-progress'] + TINY_ARGS,
      capture_output=True, text=True, env=env, cwd=REPO, timeout=300,
      check=False)
  return done, workdir, blind_copy


def batched_acting_step(blind_path, command_offset=None, num_envs=2):
  """The rollouts' jitted acting step on a tiny residual over `blind_path`:
  (frozen base, params, step, initial state, identity normaliser)."""
  config = config_lib.PPOConfig(**TINY)
  frozen = composition.load_frozen_base(blind_path, visual_layout(), 12, command_offset)
  networks = networks_lib.make_networks(646, frozen.residual_action_size, config, residual=True)
  params = networks.init(jax.random.PRNGKey(0))
  params['blind'] = frozen.variables
  step = acting.make_policy_step(networks, config, None, frozen)
  state = {'actor': networks.actor_initial_state(num_envs),
           'critic': networks.critic_initial_state(num_envs),
           'blind': frozen.initial_state(num_envs)}
  normalizer = normalization.RunningStatistics.create(646).params()
  return frozen, params, step, state, normalizer


def visual_episode_timesteps(seed, steps=25):
  """Time steps of a short visual task under small random actions."""
  env = SHORT_VISUAL(seed=seed)
  rng = np.random.RandomState(seed)
  timesteps = [env.reset()]
  for _ in range(steps):
    timesteps.append(env.step(0.05 * rng.randn(12)))
  return timesteps


@pytest.mark.slow
def test_train_command_runs_end_to_end_on_a_visual_task(residual_run):
  done, workdir, blind_copy = residual_run
  assert done.returncode == 0, done.stderr[-3000:]
  assert 'deterministic evaluation' in done.stdout
  metadata = checkpoint.read_metadata(os.path.join(workdir, 'checkpoint.npz'))
  assert metadata['task'] == 'visual_combined'
  assert metadata['observation_size'] == 646 and metadata['action_size'] == 12
  # The base as it was named (a run directory: its checkpoint's checksum).
  assert metadata['blind'] == {
      'path': os.path.dirname(blind_copy), 'sha256': checkpoint.file_sha256(blind_copy)}
  controller = agents.load_controller(workdir)
  assert isinstance(controller, residual.ResidualController)
  env = cassie_suite.load('visual_combined', seed=2)
  timestep = env.reset()
  for _ in range(5):
    action = controller.act(timestep)
    assert action.shape == (12,) and np.all(np.isfinite(action))
    timestep = env.step(action)


@pytest.mark.slow
def test_a_zero_residual_acts_as_the_blind_controller(blind_path,
                                                      residual_run):
  _, workdir, _ = residual_run
  composed = agents.load_controller(workdir)
  params = composed.residual._params  # pylint: disable=protected-access
  params['mean'] = jax.tree.map(jnp.zeros_like, params['mean'])
  blind = agents.load_controller(blind_path)
  for seed in (0, 1):
    for timestep in visual_episode_timesteps(seed):
      first_46 = dict(list(timestep.observation.items())[:4])
      assert sum(v.size for v in first_46.values()) == 46
      expected = blind.act(timestep._replace(observation=first_46))
      got = composed.act(timestep)
      np.testing.assert_array_equal(got[:10], expected)
      np.testing.assert_array_equal(got[10:], 0.0)


@pytest.mark.slow
def test_acting_adds_the_blind_controller_and_resets_its_state(blind_path):
  """The batched acting step, as in rollouts: N environments, auto-resets."""
  envs = vector_env.InProcessEnvironments(SHORT_VISUAL, [3, 4])
  frozen, params, step, state, normalizer = batched_acting_step(blind_path)
  # With a zero residual head the composition acts exactly as the blind one
  # (a fresh residual's head is small, not zero: tests/test_ppo_update.py).
  params['actor']['mean'] = jax.tree.map(jnp.zeros_like, params['actor']['mean'])
  controllers = [agents.load_controller(blind_path) for _ in range(2)]
  timestep = envs.reset([3, 4])
  firsts = 0
  for t in range(25):
    output, state = step(params, normalizer, jnp.asarray(timestep.observation),
                         jnp.asarray(timestep.first()), state,
                         jax.random.PRNGKey(0), t, deterministic=True)
    firsts += int(timestep.first().sum())
    for i, controller in enumerate(controllers):
      expected = controller.act(timestep._replace(
          step_type=timestep.step_type[i],
          observation=timestep.observation[i, :46]))
      # Float32 rounding apart: XLA compiles the batched step and the
      # controller's differently (the controller's own function run eagerly
      # differs from it by as much, ~1e-9).
      np.testing.assert_allclose(output.env_action[i, :10], expected,
                                 rtol=1e-5, atol=1e-8)
      np.testing.assert_array_equal(output.env_action[i, 10:], 0.0)
    timestep = envs.step(np.asarray(output.env_action))
  assert firsts >= 4  # Episode starts inside the run, not only at its start.
  np.testing.assert_array_equal(
      frozen.indices, np.arange(46))  # By name: the blind prefix.
  envs.close()


@pytest.mark.slow
def test_frozen_blind_parameters_are_bit_identical_after_updates(blind_path):
  config = config_lib.PPOConfig(**TINY)
  envs = vector_env.InProcessEnvironments(SHORT_VISUAL, [5, 6])
  frozen = composition.load_frozen_base(blind_path, visual_layout(), 12)
  agent = agent_lib.make_agent(config, 646, 12, 0, None, frozen)
  before = jax.tree.map(np.array, agent.learner.save()['params'])
  loop = environment_loop.EnvironmentLoop(envs, agent)
  for iteration in range(2):
    loop.run(config.rollout_length, [7 + iteration, 9 + iteration])
  envs.close()
  assert agent.learner.iteration == 2
  after = agent.learner.save()['params']
  assert set(after) == {'actor', 'critic'}  # The blind is no learner variable.
  assert not np.array_equal(before['actor']['mean']['w'],
                            after['actor']['mean']['w'])  # It did learn.
  stored, _ = checkpoint.load(blind_path)
  stored_actor = {k[len('params/actor/'):]: v for k, v in stored.items()
                  if k.startswith('params/actor/')}
  used = checkpoint.flatten_tree(frozen.variables['params'])
  assert sorted(used) == sorted(stored_actor)
  for key, value in stored_actor.items():
    assert used[key].dtype == value.dtype, key
    assert used[key].tobytes() == value.tobytes(), key
  assert checkpoint.file_sha256(blind_path) == frozen.sha256
  # And the actor acting in those iterations held exactly these arrays.
  held = agent.actor._params['blind']  # pylint: disable=protected-access
  for a, b in zip(jax.tree.leaves(held), jax.tree.leaves(frozen.variables)):
    assert np.asarray(a).tobytes() == np.asarray(b).tobytes()


@pytest.mark.slow
def test_a_missing_or_changed_blind_controller_is_a_clear_error(
    residual_run, tmp_path, capsys):
  _, workdir, blind_copy = residual_run
  original = open(blind_copy, 'rb').read()
  moved = blind_copy + '.moved'
  os.rename(blind_copy, moved)
  try:
    with pytest.raises(checkpoint.CheckpointError,
                       match=f'blind controller is missing.*{os.path.dirname(blind_copy)}'):
      agents.load_controller(workdir)
    # Told where it went, the composition loads (the checksum still fits).
    agents.load_controller(workdir, blind=moved)
  finally:
    os.rename(moved, blind_copy)
  flat, metadata = checkpoint.load(blind_copy)
  checkpoint.save(blind_copy, flat, dict(metadata, note='retrained'))
  try:
    with pytest.raises(checkpoint.CheckpointError,
                       match=f'blind controller {os.path.dirname(blind_copy)} has changed'):
      agents.load_controller(workdir)
    # Resuming on a changed blind controller is refused too.
    with pytest.raises(SystemExit):
      train.main(['--task', 'visual_combined', '--samples', '200',
                  '--workdir', workdir, '--resume', '--no-progress'])
    assert 'has changed' in capsys.readouterr().err
  finally:
    with open(blind_copy, 'wb') as f:
      f.write(original)
  agents.load_controller(workdir)
  # A --blind that is not there fails before any training.
  assert train.main(['--task', 'visual_single_gaps', '--samples', '10',
                     '--workdir', str(tmp_path / 'x'), '--blind',
                     str(tmp_path / 'nothing'), '--no-progress']) == 2
  assert 'no checkpoint file' in capsys.readouterr().err


@pytest.mark.slow
def test_a_residual_trains_on_the_task_its_blind_controller_was_trained_on(tmp_path, capsys):
  # A blind controller that sees the pelvis velocity: the visual task must
  # show it that too, whether or not --env says so; contradicting it fails.
  blind_dir = str(tmp_path / 'blind')
  trainer.train(functools.partial(cassie_suite.load, 'blind', observe_velocity=True), 'blind',
                 config_lib.PPOConfig(**TINY), blind_dir, 1, num_workers=0,
                 eval_episodes=0, show_progress=False, log=lambda _: None,
                 task_overrides={'observe_velocity': True})
  common = ['--task', 'visual_combined', '--blind', blind_dir, '--samples', '100',
            '--num-workers', '0', '--eval-episodes', '0', '--no-progress'] + TINY_ARGS
  with pytest.raises(SystemExit):
    train.main(common + ['--workdir', str(tmp_path / 'no'), '--env', 'observe_velocity=false'])
  assert 'trained with observe_velocity=True' in capsys.readouterr().err
  assert train.main(common + ['--workdir', str(tmp_path / 'run')]) == 0
  metadata = checkpoint.read_metadata(str(tmp_path / 'run' / agents.CHECKPOINT_NAME))
  assert metadata['task_overrides']['observe_velocity'] is True
  assert ['walker/heading_frame_velocity', 3] in metadata['observation_layout']
  controller = agents.load_controller(str(tmp_path / 'run'))
  assert controller.task_options == {'observe_velocity': True}


# The command offset: a documented option beyond the study's action space.

def test_a_command_offset_starts_at_zero_and_is_bounded():
  offset = residual.CommandOffset(limit=0.5)
  np.testing.assert_allclose(offset.offset(np.array([0.0, 0.01, 100.0, -100.0]), np),
                             [0.0, 0.5 * np.tanh(0.02), 0.5, -0.5])
  steep = residual.CommandOffset(limit=0.5, gain=5.0)
  np.testing.assert_allclose(steep.offset(np.array([0.0, 0.001, -0.05]), np),
                             [0.0, 0.5 * np.tanh(0.01), -0.5 * np.tanh(0.5)])
  assert offset.flat_index({'walker/robot_state': 35, 'command': 3}) == 35
  assert residual.CommandOffset(index=2).flat_index({'command': 3, 'clock': 4}) == 2
  with pytest.raises(checkpoint.CheckpointError, match='no index 3'):
    residual.CommandOffset(index=3).flat_index({'command': 3})
  with pytest.raises(checkpoint.CheckpointError, match="has no 'command'"):
    offset.flat_index({'clock': 4})
  for bad in (dict(limit=0.0), dict(limit=float('nan')), dict(gain=-1.0), dict(index=-1),
              dict(observation='')):
    with pytest.raises(ValueError, match='command offset'):
      residual.CommandOffset(**bad)
  assert residual.CommandOffset.from_dict(offset.to_dict()) == offset
  assert residual.CommandOffset.from_dict(None) is None
  assert residual.CommandOffset.from_dict(
      {'observation': 'command', 'index': 0, 'limit': 0.5}).gain == 1.0
  with pytest.raises(checkpoint.CheckpointError, match='needs observation, index, limit'):
    residual.CommandOffset.from_dict({'limit': 1.0})


def test_a_command_offset_may_reach_further_down_than_up():
  # Slowing 0.8 m/s to a standstill without asking for 1.6 m/s (issue 32).
  stop = residual.CommandOffset(limit=0.3, gain=5.0, down_limit=0.8)
  np.testing.assert_allclose(stop.offset(np.array([100.0, -100.0, 0.01, -0.01, 0.0]), np),
                             [0.3, -0.8, 0.3 * np.tanh(0.05 / 0.3), -0.8 * np.tanh(0.05 / 0.8), 0])
  # The same slope, gain, on both sides of 0: a residual at 0 starts as the base.
  step = 1e-6
  np.testing.assert_allclose(stop.offset(np.array([step, -step]), np), [5 * step, -5 * step],
                             rtol=1e-6)
  np.testing.assert_allclose(np.asarray(stop.offset(jnp.array([-100.0]))), [-0.8], rtol=1e-6)
  assert stop.to_dict()['down_limit'] == 0.8
  assert residual.CommandOffset.from_dict(stop.to_dict()) == stop
  assert 'down_limit' not in residual.CommandOffset().to_dict()
  with pytest.raises(ValueError, match='down_limit must be positive'):
    residual.CommandOffset(down_limit=0.0)
  args = train.make_parser().parse_args(
      ['--task', 'visual_multi', '--samples', '1', '--workdir', 'x', '--command-offset', '0.3',
       '--command-offset-gain', '5', '--command-offset-down', '0.8'])
  assert train._new_run(args, {})['command_offset'] == stop  # pylint: disable=protected-access


def test_the_offset_output_mirrors_as_the_input_it_offsets():
  maps = mirror_lib.MirrorMaps(
      obs_perm=np.array([1, 0, 2, 3]), obs_sign=np.array([1., 1., 1., -1.]),
      act_perm=np.array([1, 0]), act_sign=np.array([1., -1.]))
  layout = {'legs': 2, 'command': 2}
  speed = residual.mirror_with_offset(maps, residual.CommandOffset(index=0), layout)
  np.testing.assert_array_equal(speed.act_perm, [1, 0, 2])
  np.testing.assert_array_equal(speed.act_sign, [1, -1, 1])
  turn = residual.mirror_with_offset(maps, residual.CommandOffset(index=1), layout)
  np.testing.assert_array_equal(turn.act_sign, [1, -1, -1])
  speed.validate(4, 3)
  with pytest.raises(ValueError, match='mirrors onto itself'):
    residual.mirror_with_offset(maps, residual.CommandOffset(index=0), {'command': 2, 'legs': 2})
  assert residual.mirror_with_offset(None, residual.CommandOffset(), layout) is None


def _offset_observation(observation, value):
  """The blind controller's first 46 values with its forward command offset."""
  shifted = np.array(observation[..., :46], np.float32)
  shifted[..., 35] += np.float32(value)
  return shifted


@pytest.mark.slow
def test_the_acting_step_offsets_the_blind_controllers_command(blind_path):
  offset = residual.CommandOffset(limit=0.4, gain=2.0)
  frozen, params, step, state, normalizer = batched_acting_step(blind_path, offset)
  assert frozen.residual_action_size == 13 and frozen.command_index == 35
  # The residual's mean: only the offset output, at 0.3.
  params['actor']['mean']['w'] = jnp.zeros_like(params['actor']['mean']['w'])
  params['actor']['mean']['b'] = params['actor']['mean']['b'].at[-1].set(0.3)
  shifted = [agents.load_controller(blind_path) for _ in range(2)]
  plain = [agents.load_controller(blind_path) for _ in range(2)]
  envs = vector_env.InProcessEnvironments(SHORT_VISUAL, [3, 4])
  timestep = envs.reset([3, 4])
  moved = 0.0
  for t in range(12):
    output, state = step(params, normalizer, jnp.asarray(timestep.observation),
                         jnp.asarray(timestep.first()), state,
                         jax.random.PRNGKey(0), t, deterministic=True)
    assert output.action.shape == (2, 13) and output.env_action.shape == (2, 12)
    for i in range(2):
      row = timestep._replace(step_type=timestep.step_type[i])
      expected = shifted[i].act(row._replace(observation=_offset_observation(
          timestep.observation[i], 0.4 * np.tanh(2.0 * 0.3 / 0.4))))
      np.testing.assert_allclose(output.env_action[i, :10], expected, rtol=1e-5, atol=1e-6)
      np.testing.assert_array_equal(output.env_action[i, 10:], 0.0)
      unshifted = plain[i].act(row._replace(observation=timestep.observation[i, :46]))
      moved = max(moved, float(np.abs(expected - unshifted).max()))
    timestep = envs.step(np.asarray(output.env_action))
  envs.close()
  assert moved > 1e-3  # The offset changed what the blind controller did.


@pytest.fixture(scope='module')
def offset_run(blind_path, tmp_path_factory):
  """One iteration of a residual with a command offset (mirror loss on)."""
  workdir = str(tmp_path_factory.mktemp('offset'))
  trainer.train(SHORT_VISUAL, 'visual_standard', config_lib.PPOConfig(**TINY), workdir, 1,
                 num_workers=0, eval_episodes=0, show_progress=False, log=lambda _: None,
                 blind=blind_path, command_offset=residual.CommandOffset(limit=0.4))
  return workdir


@pytest.mark.slow
def test_a_controller_with_a_command_offset_acts_as_it_was_trained(blind_path, offset_run):
  metadata = checkpoint.read_metadata(os.path.join(offset_run, agents.CHECKPOINT_NAME))
  assert metadata['action_size'] == 13 and metadata['mirror_loss']
  assert metadata['command_offset'] == {'observation': 'command', 'index': 0, 'limit': 0.4,
                                        'gain': 1.0}
  composed = agents.load_controller(offset_run)
  assert composed.describe()['command_offset'] == metadata['command_offset']
  params = composed.residual._params  # pylint: disable=protected-access
  params['mean'] = {'w': jnp.zeros_like(params['mean']['w']),
                    'b': jnp.zeros(13).at[-1].set(-0.2)}
  blind = agents.load_controller(blind_path)
  for timestep in visual_episode_timesteps(0, steps=10):
    got = composed.act(timestep)
    assert got.shape == (12,)
    flat = np.concatenate([np.asarray(v, np.float32).ravel()
                           for v in list(timestep.observation.values())[:4]])
    expected = blind.act(timestep._replace(
        observation=_offset_observation(flat, 0.4 * np.tanh(-0.2 / 0.4))))
    np.testing.assert_allclose(got[:10], expected, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(got[10:], 0.0)


@pytest.mark.slow
def test_a_command_offset_is_kept_on_resume_and_needs_a_base(blind_path, offset_run, capsys):
  with pytest.raises(checkpoint.CheckpointError, match='trained with command offset'):
    trainer.train(SHORT_VISUAL, 'visual_standard', config_lib.PPOConfig(**TINY), offset_run,
                   200, resume=True, num_workers=0, eval_episodes=0, show_progress=False,
                   log=lambda _: None, blind=blind_path)
  with pytest.raises(ValueError, match='needs a blind controller'):
    trainer.train(SHORT_VISUAL, 'visual_standard', config_lib.PPOConfig(**TINY), offset_run,
                   200, command_offset=residual.CommandOffset())
  with pytest.raises(SystemExit):
    train.main(['--task', 'visual_standard', '--samples', '10', '--workdir', offset_run + '_x',
                '--blind', 'none', '--command-offset', '0.5', '--no-progress'])
  assert '--command-offset goes with --blind' in capsys.readouterr().err
  with pytest.raises(SystemExit):
    train.main(['--task', 'visual_standard', '--samples', '10', '--workdir', offset_run,
                '--resume', '--command-offset', '0.5', '--no-progress'])
  assert 'keeps the one it recorded' in capsys.readouterr().err
  with pytest.raises(SystemExit):
    train.main(['--task', 'visual_standard', '--samples', '10', '--workdir', offset_run + '_z',
                '--blind', blind_path, '--command-offset-gain', '3', '--no-progress'])
  assert '--command-offset-gain and --command-offset-down go with --command-offset' in (
      capsys.readouterr().err)
  with pytest.raises(SystemExit):
    train.main(['--task', 'visual_standard', '--samples', '10', '--workdir', offset_run + '_y',
                '--blind', blind_path, '--command-offset', '-1', '--no-progress'])
  assert 'expected a number > 0' in capsys.readouterr().err


@pytest.mark.slow
def test_the_offset_probe_reports_the_offset_the_residual_asks_for(offset_run):
  """tools/command_offset_probe.py on a residual whose offset output is fixed."""
  import importlib.util  # pylint: disable=import-outside-toplevel
  spec = importlib.util.spec_from_file_location(
      'command_offset_probe', os.path.join(REPO, 'tools', 'command_offset_probe.py'))
  probe = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(probe)
  composed = agents.load_controller(offset_run)
  params = composed.residual._params  # pylint: disable=protected-access
  params['mean'] = {'w': jnp.zeros_like(params['mean']['w']),
                    'b': jnp.zeros(13).at[-1].set(0.25)}
  env = SHORT_VISUAL(seed=1)
  offsets, xs = probe.offsets_along_episode(composed, env)
  env.close()
  assert len(offsets) == len(xs) == 10  # the 0.2 s episode
  np.testing.assert_allclose(offsets, 0.4 * np.tanh(0.25 / 0.4), rtol=1e-6)
  assert composed.residual.act.__func__ is type(composed.residual).act  # put back


def test_the_probe_controllers_shift_only_the_forward_command():
  """tools/probe_controllers.py: the inner controller sees command[0] + shift."""
  import importlib.util  # pylint: disable=import-outside-toplevel
  import dm_env  # pylint: disable=import-outside-toplevel
  from agents import core  # pylint: disable=import-outside-toplevel
  spec = importlib.util.spec_from_file_location(
      'probe_controllers', os.path.join(REPO, 'tools', 'probe_controllers.py'))
  module = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(module)

  class Echo(core.Controller):
    observation_names = ['command', 'clock']
    def reset(self):
      pass
    def act(self, timestep):
      return np.concatenate([timestep.observation['command'], timestep.observation['clock']])
    def describe(self):
      return {'kind': 'echo'}

  shifted = module.ShiftedCommand(Echo(), -0.3)
  observation = {'command': np.array([0.8, 0.1, -0.2]), 'clock': np.array([0.5, 0.5])}
  got = shifted.act(dm_env.restart(observation))
  np.testing.assert_allclose(got, [0.5, 0.1, -0.2, 0.5, 0.5])
  np.testing.assert_array_equal(observation['command'], [0.8, 0.1, -0.2])  # not changed
  assert shifted.observation_names == ['command', 'clock']
