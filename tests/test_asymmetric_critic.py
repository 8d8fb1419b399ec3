"""An asymmetric actor-critic: privileged values the critic reads and the
actor, and so every controller, does not."""

import collections

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import agents
from agents.controllers import checkpoint
from agents.controllers import observations
from agents.ppo import networks as networks_lib
from agents.training import trainer
import toy_envs


def test_the_actor_ignores_the_privileged_values_and_the_critic_reads_them():
  config = toy_envs.tiny_config()
  plain = networks_lib.make_networks(4, 2, config)
  asymmetric = networks_lib.make_networks(4, 2, config, privileged_size=3)
  assert asymmetric.input_size == 7 and plain.input_size == 4
  key = jax.random.PRNGKey(0)
  params = asymmetric.init(key)
  # The actor's parameters are the plain network's: a controller loads them alike.
  jax.tree.map(np.testing.assert_array_equal, params['actor'], plain.init(key)['actor'])
  assert params['critic']['lstm_0/linear']['w'].shape[0] == 7 + 16
  inputs = jax.random.normal(jax.random.PRNGKey(1), (5, 2, 7))
  changed = inputs.at[..., 4:].add(3.0)
  first = jnp.zeros((5, 2), bool).at[0].set(True)

  def act(x):
    return asymmetric.actor_apply(params['actor'], x, first, asymmetric.actor_initial_state(2))[0]

  def value(x):
    return asymmetric.critic_apply(params['critic'], x, first,
                                   asymmetric.critic_initial_state(2))[0]

  np.testing.assert_array_equal(act(inputs), act(changed))
  np.testing.assert_array_equal(
      act(inputs), plain.actor_apply(params['actor'], inputs[..., :4], first,
                                     plain.actor_initial_state(2))[0])
  assert np.abs(np.asarray(value(inputs) - value(changed))).max() > 1e-3
  with pytest.raises(ValueError, match='privileged_size'):
    networks_lib.make_networks(4, 2, config, privileged_size=-1)


def test_the_privileged_observation_must_come_last():
  layout = collections.OrderedDict([('a', 2), ('privileged', 3)])
  actor, size = observations.split_privileged(layout)
  assert list(actor.items()) == [('a', 2)] and size == 3
  assert observations.split_privileged({'a': 2}) == (collections.OrderedDict(a=2), 0)
  with pytest.raises(ValueError, match='must come last'):
    observations.split_privileged(collections.OrderedDict([('privileged', 3), ('a', 2)]))


def test_a_run_with_a_privileged_critic_ships_a_controller_that_never_reads_it(tmp_path):
  config = toy_envs.tiny_config(num_envs=2, rollout_length=32, sequence_length=16)
  trainer.train(toy_envs.PrivilegedPointMass, 'point_mass', config, str(tmp_path), 64,
                seed=0, num_workers=0, eval_episodes=0, show_progress=False,
                log=lambda _: None)
  flat, metadata = checkpoint.load(str(tmp_path / 'checkpoint.npz'))
  assert metadata['privileged_size'] == 2 and metadata['observation_size'] == 4
  assert [name for name, _ in metadata['observation_layout']] == ['position', 'goal']
  assert flat['normalizer/mean'].shape == (6,)
  # The critic saw the privileged values; their statistics are not the actor's.
  assert flat['params/critic/lstm_0/linear/w'].shape[0] == 6 + 16
  controller = agents.load_controller(str(tmp_path))
  assert controller.observation_names == ['position', 'goal']
  # The same episode with and without the privileged values: the controller
  # picks its own names, so it acts alike on both, and the task it is
  # tested on need not know them.
  actions = []
  for env in (toy_envs.PointMass(seed=4), toy_envs.PrivilegedPointMass(seed=4)):
    controller.reset()
    timestep, taken = env.reset(), []
    for _ in range(6):
      taken.append(controller.act(timestep))
      timestep = env.step(taken[-1])
    actions.append(np.array(taken))
  np.testing.assert_array_equal(actions[0], actions[1])
  assert np.abs(actions[0]).max() > 0
  # A stage started from it must keep the privileged critic.
  with pytest.raises(checkpoint.CheckpointError, match='privileged values'):
    trainer.train(toy_envs.PointMass, 'point_mass', config, str(tmp_path / 'stage'), 64,
                  seed=0, num_workers=0, eval_episodes=0, show_progress=False,
                  log=lambda _: None, init_from=str(tmp_path))


@pytest.mark.slow
def test_rollout_workers_build_the_privileged_critic_too(tmp_path):
  config = toy_envs.tiny_config(num_envs=2, rollout_length=32, sequence_length=16)
  results = []
  for workers in (0, 1):
    workdir = tmp_path / f'workers{workers}'
    trainer.train(toy_envs.PrivilegedPointMass, 'point_mass', config, str(workdir), 32,
                  seed=1, num_workers=workers, eval_episodes=0, show_progress=False,
                  log=lambda _: None)
    results.append(checkpoint.load(str(workdir / 'checkpoint.npz'))[0])
  # A worker that fed the actor the privileged values would fail; one that
  # dropped them from the critic would record other values.
  np.testing.assert_allclose(results[0]['normalizer/mean'], results[1]['normalizer/mean'],
                             rtol=1e-6)
  np.testing.assert_allclose(results[0]['params/critic/value/w'],
                             results[1]['params/critic/value/w'], rtol=1e-4, atol=1e-6)
