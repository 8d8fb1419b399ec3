"""agents.load_controller: a trained policy in a plain dm_env loop."""

import collections

import jax.numpy as jnp
import numpy as np
import pytest

import agents
from agents.controllers import checkpoint
from agents.training import trainer
import toy_envs


@pytest.fixture(scope='module')
def workdir(tmp_path_factory):
  path = tmp_path_factory.mktemp('run')
  config = toy_envs.tiny_config(num_envs=2, rollout_length=32,
                                sequence_length=16)
  trainer.train(toy_envs.PointMass, 'point_mass', config, str(path), 64,
                 seed=0, num_workers=0, eval_episodes=0, show_progress=False,
              log=lambda _: None)
  return path


def episode_actions(controller, seed, steps=12):
  env = toy_envs.PointMass(seed=seed)
  timestep = env.reset()
  controller.reset()
  actions = []
  for _ in range(steps):
    action = controller.act(timestep)
    actions.append(action)
    timestep = env.step(action)
  return np.array(actions)


@pytest.mark.slow
def test_controller_drives_a_plain_dm_env_loop(workdir):
  controller = agents.load_controller(str(workdir))  # A directory works too.
  env = toy_envs.PointMass(seed=1)
  timestep = env.reset()
  steps = 0
  while not timestep.last():
    action = controller.act(timestep)
    assert action.shape == (2,) and action.dtype == np.float64
    timestep = env.step(action)
    steps += 1
  assert steps == 40
  assert controller.metadata['task'] == 'point_mass'


@pytest.mark.slow
def test_deterministic_by_default_and_reset_forgets(workdir):
  controller = agents.load_controller(str(workdir / 'checkpoint.npz'))
  first = episode_actions(controller, seed=2)
  np.testing.assert_array_equal(first, episode_actions(controller, seed=2))
  noisy = agents.load_controller(str(workdir), deterministic=False)
  assert not np.allclose(first, episode_actions(noisy, seed=2))


@pytest.mark.slow
def test_sampled_actions_draw_fresh_noise_each_step(workdir):
  # The mean action skips the key split; sampling must still advance the key.
  noisy = agents.load_controller(str(workdir), deterministic=False)
  timestep = toy_envs.PointMass(seed=4).reset()
  noisy.reset()
  one = noisy.act(timestep)
  noisy.reset()
  assert not np.allclose(one, noisy.act(timestep))


@pytest.mark.slow
def test_controller_acts_with_the_trained_mean(workdir):
  # Same numbers as the learner's own actor network on the same inputs.
  controller = agents.load_controller(str(workdir))
  tree, _ = checkpoint.load(str(workdir / 'checkpoint.npz'))
  assert any(k.startswith('params/actor/') for k in tree)
  env = toy_envs.PointMass(seed=3)
  timestep = env.reset()
  net = controller._networks  # pylint: disable=protected-access
  obs = (timestep.observation['position'], timestep.observation['goal'])
  flat = np.concatenate(obs)
  norm = controller._normalizer  # pylint: disable=protected-access
  expected, _, _ = net.actor_apply(
      controller._params,  # pylint: disable=protected-access
      jnp.clip((flat - norm.mean) / norm.std, -10, 10)[None, None],
      jnp.ones((1, 1), bool), net.actor_initial_state(1))
  np.testing.assert_allclose(controller.act(timestep), expected[0, 0],
                             rtol=1e-5)


@pytest.mark.slow
def test_wrong_environment_is_refused(workdir):
  controller = agents.load_controller(str(workdir))
  with pytest.raises(ValueError, match='layout'):
    controller.act(toy_envs.CueRecall().reset())


def test_missing_checkpoint_is_a_clear_error(tmp_path):
  with pytest.raises(checkpoint.CheckpointError, match='no checkpoint file'):
    agents.load_controller(str(tmp_path))


def test_task_options_are_the_interface_options_it_was_trained_with():
  from agents.controllers import controller as controller_lib
  metadata = {'task_overrides': {'stand_gait': True, 'min_reward': 0.4,
                                 'velocity_window': 0.7}}
  assert controller_lib.task_options_of(metadata) == {'stand_gait': True}
  assert controller_lib.task_options_of({'task_overrides': {'min_reward': 0.4}}) == {}
  assert controller_lib.task_options_of({}) == {}


@pytest.mark.slow
def test_a_trained_controller_reports_its_task_options(workdir):
  assert agents.load_controller(str(workdir)).task_options == {}


@pytest.mark.slow
def test_extra_observations_are_ignored_and_missing_ones_refused(workdir):
  # A dict may hold more than the controller was trained on (a heading hold
  # reads the pelvis velocity beside it); it acts on its own names only.
  env = toy_envs.PointMass(seed=3)
  timestep = env.reset()
  plain = agents.load_controller(str(workdir)).act(timestep)
  extra = collections.OrderedDict(timestep.observation, velocity=np.ones(3, np.float32))
  extra.move_to_end('position')  # another order, too: names decide
  np.testing.assert_array_equal(
      agents.load_controller(str(workdir)).act(timestep._replace(observation=extra)), plain)
  missing = collections.OrderedDict(position=timestep.observation['position'])
  with pytest.raises(ValueError, match='lacks part'):
    agents.load_controller(str(workdir)).act(timestep._replace(observation=missing))
  resized = collections.OrderedDict(timestep.observation, goal=np.zeros(3, np.float32))
  with pytest.raises(ValueError, match='lacks part'):
    agents.load_controller(str(workdir)).act(timestep._replace(observation=resized))
