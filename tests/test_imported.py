"""Imported networks (agents/controllers/imported.py): torch LSTM weights, input adapters, folding."""
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from agents.controllers import composition
from agents.controllers import controller as controller_lib
from agents.controllers import imported
from agents.ppo import networks as networks_lib
from agents.ppo import config as config_lib

SHIPPED = os.path.join(os.path.dirname(__file__), os.pardir, "controllers", "framework_blind")


def _sigmoid(x):
  return 1.0 / (1.0 + np.exp(-x))


def torch_lstm_reference(state, inputs, layers, head="means"):
  """torch.nn.LSTM + Linear in numpy, in torch's conventions: gates (i, f, g, o),
  two biases, no forget-gate offset."""
  outputs = []
  h = [np.zeros(state[f"lstm.weight_hh_l{k}"].shape[1]) for k in range(layers)]
  c = [np.zeros_like(x) for x in h]
  for x in inputs:
    for k in range(layers):
      gates = (state[f"lstm.weight_ih_l{k}"] @ x + state[f"lstm.bias_ih_l{k}"]
               + state[f"lstm.weight_hh_l{k}"] @ h[k] + state[f"lstm.bias_hh_l{k}"])
      i, f, g, o = np.split(gates, 4)
      c[k] = _sigmoid(f) * c[k] + _sigmoid(i) * np.tanh(g)
      h[k] = _sigmoid(o) * np.tanh(c[k])
      x = h[k]
    outputs.append(state[f"{head}.weight"] @ x + state[f"{head}.bias"])
  return np.array(outputs)


def toy_torch_state(inputs=5, hidden=(4, 3), actions=2, seed=0):
  rng = np.random.RandomState(seed)
  state, width = {}, inputs
  for k, size in enumerate(hidden):
    state[f"lstm.weight_ih_l{k}"] = rng.randn(4 * size, width) * 0.5
    state[f"lstm.weight_hh_l{k}"] = rng.randn(4 * size, size) * 0.5
    state[f"lstm.bias_ih_l{k}"] = rng.randn(4 * size) * 0.5
    state[f"lstm.bias_hh_l{k}"] = rng.randn(4 * size) * 0.5
    width = size
  state["means.weight"] = rng.randn(actions, width)
  state["means.bias"] = rng.randn(actions)
  return state


def haiku_outputs(params, inputs, hidden):
  config = config_lib.PPOConfig(hidden_sizes=hidden, critic_hidden_sizes=hidden)
  networks = networks_lib.make_networks(inputs.shape[1], params["mean"]["b"].shape[0], config)
  mean, _, _ = networks.actor_apply(
      jax.tree.map(jnp.asarray, params), jnp.asarray(inputs, jnp.float32)[:, None],
      jnp.zeros((len(inputs), 1), bool), networks.actor_initial_state(1))
  return np.asarray(mean[:, 0])


def test_a_torch_lstm_runs_the_same_as_our_haiku_network():
  # Unequal layer widths and non-zero biases everywhere: a wrong gate order,
  # a dropped bias or Haiku's forget +1 left in would each show.
  state = toy_torch_state()
  inputs = np.random.RandomState(1).randn(12, 5)
  params = imported.torch_lstm_to_haiku(state, "means", "mean")
  np.testing.assert_allclose(haiku_outputs(params, inputs, (4, 3)),
                             torch_lstm_reference(state, inputs, 2), atol=1e-5)


def test_not_an_lstm_is_refused():
  with pytest.raises(ValueError, match="not an LSTM"):
    imported.torch_lstm_to_haiku({"means.weight": np.zeros((1, 1))}, "means", "mean")


ADAPTER = {"inputs": [
    {"observation": "b", "start": 0, "stop": 2},
    {"observation": "a", "start": 1, "stop": 2, "scale": -1.0, "offset": 1.0},
    {"observation": "a", "start": 0, "stop": 2}]}
LAYOUT = [("a", 3), ("b", 2)]


def test_an_adapter_picks_inputs_by_name_with_scale_and_offset():
  adapter = imported.InputAdapter.from_dict(ADAPTER)
  observation = {"a": np.array([1.0, 2.0, 3.0]), "b": np.array([10.0, 20.0])}
  np.testing.assert_array_equal(adapter.apply(observation), [10, 20, -1, 1, 2])
  matrix, bias = adapter.affine(LAYOUT)
  flat = np.concatenate([observation["a"], observation["b"]])
  np.testing.assert_array_equal(matrix @ flat + bias, [10, 20, -1, 1, 2])
  assert adapter.observation_names == ["b", "a"] and adapter.input_size == 5
  with pytest.raises(ValueError, match="'b'"):
    adapter.affine([("a", 3)])
  with pytest.raises(ValueError, match="at least 2"):
    adapter.affine([("a", 3), ("b", 1)])
  with pytest.raises(ValueError, match="observation, start, stop"):
    imported.InputAdapter.from_dict({"inputs": [{"observation": "a"}]})


def test_folding_the_adapter_and_offset_into_the_network_changes_no_action():
  state = toy_torch_state(inputs=5)
  params = imported.torch_lstm_to_haiku(state, "means", "mean")
  adapter = imported.InputAdapter.from_dict(ADAPTER)
  matrix, bias = adapter.affine(LAYOUT)
  offset = np.array([0.5, -0.25])
  folded = imported.fold_adapter(params, matrix, bias, offset)
  observations = np.random.RandomState(2).randn(10, 5)
  np.testing.assert_allclose(
      haiku_outputs(folded, observations, (4, 3)),
      haiku_outputs(params, observations @ matrix.T + bias, (4, 3)) + offset, atol=1e-5)


@pytest.mark.slow
@pytest.mark.shipped
def test_the_shipped_framework_network_reproduces_the_torch_outputs():
  fixture = np.load(os.path.join(SHIPPED, "fixture.npz"))
  policy = controller_lib.load_policy(os.path.join(SHIPPED, "network.npz"))
  mean, _, _ = policy.networks.actor_apply(
      policy.params, jnp.asarray(fixture["inputs"])[:, None],
      jnp.zeros((len(fixture["inputs"]), 1), bool), policy.networks.actor_initial_state(1))
  np.testing.assert_allclose(np.asarray(mean[:, 0]), fixture["outputs"], atol=1e-5)
  assert policy.metadata["source"]["repository"] == "osudrl/roadrunner"
  assert os.path.exists(os.path.join(SHIPPED, "LICENSE"))


@pytest.mark.shipped
def test_the_shipped_framework_controller_adds_the_right_hip_roll_offset():
  spec = composition.read_spec(SHIPPED)
  offset = np.array(spec["root"]["action_offset"])
  np.testing.assert_allclose(offset, [0, 0, 0, 0, 0, 0.009, 0, 0, 0, 0], atol=1e-9)
