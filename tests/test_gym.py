"""Every task as a Gymnasium environment, through shimmy's dm_control wrapper.

Needs the `gym` extra (pip install -e ".[gym]"); skipped without it.
"""

import numpy as np
import pytest

cassie_suite = pytest.importorskip('cassie_suite')
pytest.importorskip('shimmy')
pytest.importorskip('gymnasium')
from gymnasium.utils import env_checker  # pylint: disable=g-import-not-at-top,wrong-import-position
from shimmy import dm_control_compatibility  # pylint: disable=g-import-not-at-top,wrong-import-position

# check_env's advice for unbounded spaces: PD target offsets and
# observations have no natural bounds.
UNBOUNDED = [
    'ignore:.*Box (action|observation) space (minimum|maximum) value is.*infinity',
    'ignore:.*For Box action spaces, we recommend using a symmetric and normalized space',
]


@pytest.mark.filterwarnings(*UNBOUNDED)
@pytest.mark.parametrize('name', cassie_suite.ALL_TASKS)
def test_every_task_passes_gymnasiums_check(name):
  env = dm_control_compatibility.DmControlCompatibilityV0(cassie_suite.load(name, seed=0))
  assert env.env_type is dm_control_compatibility.EnvType.COMPOSER
  visual = name != 'blind'
  assert ('height_map' in env.observation_space.spaces) == visual
  assert env.action_space.shape == ((12,) if visual else (10,))
  env_checker.check_env(env, skip_render_check=True)  # seeded resets replay, a few steps
  obs, _ = env.reset(seed=3)
  obs, reward, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
  assert obs in env.observation_space
  assert np.isfinite(reward) and not truncated and not terminated
  env.close()


@pytest.mark.filterwarnings(*UNBOUNDED)
def test_a_seeded_reset_replays_a_regimens_episodes():
  """reset(seed=N) reseeds the whole regimen: terrains drawn and their worlds."""
  def episodes(env, seed):
    out = [env.reset(seed=seed)[0]]
    terrains = [env.unwrapped.task.terrain_name]
    for _ in range(3):
      out.append(env.reset()[0])
      terrains.append(env.unwrapped.task.terrain_name)
    return terrains, out

  wrap = dm_control_compatibility.DmControlCompatibilityV0
  used = wrap(cassie_suite.load('visual_multi', seed=0))
  fresh = wrap(cassie_suite.load('visual_multi', seed=1))
  episodes(used, 5)  # advance it
  terrains, first = episodes(used, 11)
  again, second = episodes(fresh, 11)
  assert terrains == again
  for a, b in zip(first, second):
    assert env_checker.data_equivalence(a, b, exact=True)
  used.close()
  fresh.close()
