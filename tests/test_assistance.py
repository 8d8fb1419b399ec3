"""The fading virtual hand of the training curriculum (tasks/assistance.py)."""
import numpy as np
import pytest

import cassie_suite
from cassie_suite.tasks import assistance


def test_upright_gets_only_the_weight_support_and_a_tilt_is_righted():
  hand = assistance.Assistance(strength=1.0, fade_steps=10)
  wrench = hand.wrench(np.array([1.0, 0, 0, 0]), np.zeros(3))
  np.testing.assert_allclose(wrench, [0, 0, assistance.SUPPORT_FRACTION * assistance.BODY_WEIGHT,
                                      0, 0, 0])
  theta = 0.2  # pitched forward about +y
  wrench = hand.wrench(np.array([np.cos(theta / 2), 0, np.sin(theta / 2), 0]), np.zeros(3))
  strength = 1.0 - 1 / 10  # one step already done
  np.testing.assert_allclose(wrench[3:], [0, -strength * assistance.KP * np.sin(theta), 0],
                             atol=1e-9)
  # Tilting rates are damped; yaw rate is not touched.
  wrench = hand.wrench(np.array([1.0, 0, 0, 0]), np.array([0.5, 0, 2.0]))
  np.testing.assert_allclose(wrench[3:], [-(1 - 2 / 10) * assistance.KD * 0.5, 0, 0], atol=1e-9)


def test_it_fades_to_zero():
  hand = assistance.Assistance(strength=2.0, fade_steps=4)
  sizes = [hand.wrench(np.array([1.0, 0, 0, 0]), np.zeros(3))[2] for _ in range(6)]
  np.testing.assert_allclose(np.array(sizes) / (assistance.SUPPORT_FRACTION * assistance.BODY_WEIGHT),
                             [2.0, 1.5, 1.0, 0.5, 0.0, 0.0])


def test_full_support_keeps_a_limp_robot_up_and_none_does_not():
  lasted = {}
  for spec in (None, {"strength": 2.0, "fade_steps": 10**6}):
    env = cassie_suite.load("blind", seed=0, time_limit=2.0, assistance=spec)
    env.reset()
    steps = 0
    while True:
      steps += 1
      if env.step(np.zeros(10)).last():
        break
    lasted[spec is None] = (steps, env.task.end_reason)
  assert lasted[True][1] == "pelvis_low" and lasted[True][0] < 60
  assert lasted[False] == (100, "time_limit")


@pytest.mark.parametrize("spec", [-1.0, {"strength": 1, "fade": 5}, {"fade_steps": 0}, True, "x"])
def test_bad_specs_are_refused(spec):
  with pytest.raises(ValueError, match="assistance"):
    cassie_suite.load("blind", assistance=spec)
