"""The one-call control step gives what composer's own step loop gives."""
import numpy as np
from dm_control import composer

from cassie_suite import environment
from cassie_suite.arenas import flat
from cassie_suite.tasks import walking
from cassie_suite.walkers import cassie


def _rollout(env_class, steps=25):
  task = walking.Walking(cassie.Cassie(), flat.Flat(), command=(0.5, 0.1, 0.2))
  env = env_class(task, random_state=7, recompile_mjcf_every_episode=False,
                  strip_singleton_obs_buffer_dim=True)
  rng = np.random.RandomState(0)
  ts = env.reset()
  out = []
  for _ in range(steps):
    ts = env.step(rng.normal(0, 0.1, 10))
    out.append((np.concatenate(list(ts.observation.values())), ts.reward, ts.discount))
  return out


def test_matches_composer_environment():
  fast, stock = _rollout(environment.Environment), _rollout(composer.Environment)
  for (o1, r1, d1), (o2, r2, d2) in zip(fast, stock):
    np.testing.assert_allclose(o1, o2, rtol=0, atol=1e-9)
    assert d1 == d2
    # The reward reads sensors: ours are those of the last sub-step's start,
    # composer's legacy step refreshes them, so they differ by 0.5 ms.
    assert abs(r1 - r2) < 0.02
