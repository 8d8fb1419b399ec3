"""Time-correlated exploration noise (PPOConfig.noise_correlation): an AR(1)
process with N(0, 1) steps, restarted at each episode, the same in blocks of
environments as in one batch, and never handed to the learner."""
import dm_env
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from agents.ppo import acting
from agents.ppo import config as config_lib
from agents.ppo import networks as networks_lib
from agents.ppo import normalization

OBS, ACT, ENVS = 4, 3, 6


def test_the_ar1_steps_have_unit_variance_and_the_asked_correlation():
  rho, steps, rows = 0.9, 4000, 8
  fresh = np.random.RandomState(0).randn(steps, rows, 1).astype(np.float32)
  restart = np.zeros(rows, bool)
  noise, series = jnp.zeros((rows, 1)), []
  for t in range(steps):
    noise = acting.correlated_noise(rho, noise, fresh[t], restart | (t == 0))
    series.append(np.asarray(noise)[:, 0])
  series = np.array(series)
  np.testing.assert_array_equal(series[0], fresh[0, :, 0])  # the first step is fresh
  assert series.std() == pytest.approx(1.0, abs=0.05)
  lag1 = np.mean([np.corrcoef(series[:-1, r], series[1:, r])[0, 1] for r in range(rows)])
  assert lag1 == pytest.approx(rho, abs=0.02)
  # A restarted row takes the fresh draw and forgets its past.
  again = acting.correlated_noise(rho, noise, fresh[0], np.arange(rows) % 2 == 0)
  np.testing.assert_array_equal(np.asarray(again)[::2], fresh[0, ::2])
  np.testing.assert_allclose(np.asarray(again)[1::2],
                             rho * np.asarray(noise)[1::2] + np.sqrt(1 - rho**2) * fresh[0, 1::2],
                             rtol=1e-6)


def test_the_correlation_must_lie_in_zero_to_one():
  for bad in (-0.1, 1.0):
    with pytest.raises(ValueError, match="noise_correlation must lie in"):
      config_lib.PPOConfig(noise_correlation=bad).validate()


class _Source:
  def __init__(self, params, normalizer):
    self._values = {"params": params, "normalizer": normalizer, "iteration": 0}

  def get_variables(self, names):
    return [self._values[n] for n in names]


def _actor(rho, num_envs=ENVS, env_rows=None):
  config = config_lib.PPOConfig(hidden_sizes=(8,), critic_hidden_sizes=(8,), num_envs=ENVS,
                                rollout_length=12, sequence_length=4, num_minibatches=1,
                                init_std=0.5, noise_correlation=rho)
  networks = networks_lib.make_networks(OBS, ACT, config)
  params = networks.init(jax.random.PRNGKey(0))
  normalizer = normalization.RunningStatistics.create(OBS).params(False)

  def zero_state(n):
    return {"actor": networks.actor_initial_state(n), "critic": networks.critic_initial_state(n)}

  return acting.RolloutActor(networks, config, _Source(params, normalizer), zero_state,
                             num_envs, seed=3, env_rows=env_rows)


def _run(actor, observations, firsts):
  """Acts through the steps; returns (actions - means) / stds [T, N] and the rollout."""
  def timestep(t):
    kind = np.where(firsts[t], dm_env.StepType.FIRST, dm_env.StepType.MID)
    zeros = np.zeros(len(kind), np.float32)
    return dm_env.TimeStep(kind, zeros, zeros + 1, observations[t])

  actor.observe_first(timestep(0))
  for t in range(len(observations)):
    actor.select_action(observations[t])
    actor.observe(None, timestep(min(t + 1, len(observations) - 1)))
  rollout = actor.take_rollout()
  return (rollout.action - rollout.mean) / np.exp(rollout.log_std), rollout


def _inputs():
  rng = np.random.RandomState(1)
  observations = rng.randn(12, ENVS, OBS).astype(np.float32)
  firsts = np.zeros((12, ENVS), bool)
  firsts[0] = True
  firsts[7, 2] = True  # environment 2 starts a new episode at step 7
  return observations, firsts


def test_a_correlated_actor_carries_its_noise_and_restarts_it_with_the_episode():
  observations, firsts = _inputs()
  white, _ = _run(_actor(0.0), observations, firsts)
  red, rollout = _run(_actor(0.8), observations, firsts)
  # The same fresh draws: step 0 and the restarted environment's step 7 agree.
  np.testing.assert_allclose(red[0], white[0], rtol=1e-4, atol=1e-5)
  np.testing.assert_allclose(red[7, 2], white[7, 2], rtol=1e-4, atol=1e-5)
  expected = np.where(firsts[1:, :, None], white[1:], 0.8 * red[:-1] + 0.6 * white[1:])
  np.testing.assert_allclose(red[1:], expected, rtol=1e-3, atol=1e-4,
                             err_msg="e_t = rho e_(t-1) + sqrt(1 - rho^2) xi_t")
  assert set(rollout.chunk_states) == {"actor", "critic"}  # the learner's networks only


def test_blocks_of_environments_draw_the_whole_batchs_correlated_noise():
  observations, firsts = _inputs()
  whole, _ = _run(_actor(0.8), observations, firsts)
  rows = [acting.EnvRows(0, 2, ENVS), acting.EnvRows(2, ENVS, ENVS)]
  parts = [_run(_actor(0.8, r.stop - r.start, r), observations[:, r.start:r.stop],
                firsts[:, r.start:r.stop])[0] for r in rows]
  np.testing.assert_allclose(np.concatenate(parts, axis=1), whole, rtol=1e-4, atol=1e-5)
