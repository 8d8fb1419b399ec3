"""A stage that adds observations starts as its source (agents/controllers/new_inputs.py)."""

import jax
import numpy as np
import pytest

from agents.controllers import checkpoint
from agents.controllers import new_inputs
from agents.ppo import normalization
from agents.training import trainer
from agents.ppo import agent as agent_lib
from agents.ppo import config as config_lib

SOURCE = [('position', 2), ('goal', 2)]
TARGET = [('position', 2), ('velocity', 3), ('goal', 2)]
CONFIG = dict(num_envs=2, rollout_length=16, sequence_length=8, num_minibatches=1,
              num_epochs=1, hidden_sizes=(8,), critic_hidden_sizes=(8,))


def test_widen_puts_old_rows_under_their_names_and_zeros_for_new_ones():
  w = np.arange(9 * 3, dtype=np.float32).reshape(9, 3)  # 4 inputs, then 5 hidden
  flat = {'params/w': w, 'params/b': np.ones(3, np.float32),
          'normalizer/count': np.asarray(10.0), 'normalizer/mean': np.array([1., 2., 3., 4.]),
          'normalizer/m2': np.array([10., 20., 30., 40.])}
  template = {'params/w': np.zeros((12, 3), np.float32), 'params/b': np.zeros(3, np.float32),
              'normalizer/count': np.asarray(0.0), 'normalizer/mean': np.zeros(7),
              'normalizer/m2': np.zeros(7)}
  out = new_inputs.widen(flat, template, SOURCE, TARGET)
  np.testing.assert_array_equal(out['params/w'][[0, 1, 5, 6]], w[:4])
  np.testing.assert_array_equal(out['params/w'][2:5], 0)
  np.testing.assert_array_equal(out['params/w'][7:], w[4:])  # hidden rows follow
  np.testing.assert_array_equal(out['params/b'], 1)
  np.testing.assert_array_equal(out['normalizer/mean'], [1, 2, 0, 0, 0, 3, 4])
  np.testing.assert_array_equal(out['normalizer/m2'], [10, 20, 10, 10, 10, 30, 40])
  assert new_inputs.added_names(SOURCE, TARGET) == ['velocity']


@pytest.mark.parametrize('target, message', [
    ([('position', 2), ('velocity', 3)], "'goal'"),              # dropped
    ([('position', 3), ('goal', 2)], "'position'"),              # resized
    ([('goal', 2), ('velocity', 3), ('position', 2)], 'reorders'),
])
def test_widen_refuses_what_is_not_an_addition(target, message):
  flat = {'normalizer/mean': np.zeros(4)}
  with pytest.raises(checkpoint.CheckpointError, match=message):
    new_inputs.widen(flat, {'normalizer/mean': np.zeros(5)}, SOURCE, target)


def _agent(size, seed):
  config = config_lib.PPOConfig(**CONFIG)
  return agent_lib.make_agent(config, size, 2, seed), config


def _means(agent, observations):
  learner = agent.learner
  params = learner.save()['params']
  norm = learner.normalizer_params()
  networks = learner._networks  # pylint: disable=protected-access
  obs = normalization.normalize(observations, norm, 10.0)
  first = np.zeros(observations.shape[:2], bool)
  first[0] = True
  mean, _, _ = networks.actor_apply(params['actor'], obs, first,
                                    networks.actor_initial_state(observations.shape[1]))
  value, _ = networks.critic_apply(params['critic'], obs, first,
                                   networks.critic_initial_state(observations.shape[1]))
  return np.asarray(mean), np.asarray(value)


@pytest.mark.slow
def test_a_widened_agent_acts_and_values_as_its_source_whatever_the_new_inputs(tmp_path):
  source, _ = _agent(4, seed=1)
  source.learner._normalizer.update(  # pylint: disable=protected-access
      np.random.RandomState(0).normal(2.0, 3.0, size=(100, 4)))
  state = source.learner.save()
  state['opt_state'] = jax.tree.map(lambda x: x + 0.5 if x.ndim else x, state['opt_state'])
  source.learner.restore(state)
  path = str(tmp_path / 'checkpoint.npz')
  checkpoint.save(path, source.learner.save(), {
      'observation_size': 4, 'action_size': 2,
      'observation_layout': [list(x) for x in SOURCE]})
  widened, _ = _agent(7, seed=2)
  record = trainer.warm_start(widened.learner, path, 7, 2, layout=TARGET)
  assert record['added_inputs'] == ['velocity'] and record['optimizer'] == 'carried'

  old = np.random.RandomState(3).normal(size=(6, 3, 4)).astype(np.float32)
  for extra in (np.zeros((6, 3, 3)), np.random.RandomState(4).normal(0, 5, size=(6, 3, 3))):
    new = np.concatenate([old[..., :2], extra.astype(np.float32), old[..., 2:]], axis=-1)
    for got, want in zip(_means(widened, new), _means(source, old)):
      np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
  # Adam's moments came along (the source's were set non-zero), with zeros
  # in the new rows.
  before = checkpoint.flatten_tree(source.learner.save())
  after = checkpoint.flatten_tree(widened.learner.save())
  keys = [k for k in before if k.startswith('opt_state') and k.endswith('lstm_0/linear/w')]
  assert len(keys) == 4  # mu and nu of actor and critic
  for key in keys:
    np.testing.assert_array_equal(after[key][2:5], 0)
    np.testing.assert_array_equal(np.delete(after[key], [2, 3, 4], axis=0), before[key])


def test_a_different_size_without_layouts_is_refused(tmp_path):
  source, _ = _agent(4, seed=1)
  path = str(tmp_path / 'checkpoint.npz')
  checkpoint.save(path, source.learner.save(), {'observation_size': 4, 'action_size': 2})
  widened, _ = _agent(7, seed=2)
  with pytest.raises(checkpoint.CheckpointError, match='observation size 4'):
    trainer.warm_start(widened.learner, path, 7, 2, layout=TARGET)
