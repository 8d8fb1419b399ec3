import numpy as np
import pytest

from cassie_suite.tasks import clock


def test_swing_windows_alternate():
  c = clock.Clock()
  c.phase = 0.25  # left in stance (first half), right in swing
  np.testing.assert_allclose(c.swing_weights(0.2), [0.0, 1.0])
  c.phase = 0.75
  np.testing.assert_allclose(c.swing_weights(0.2), [1.0, 0.0])


def test_linear_ramps():
  # r = 0.5, p = 0.2: ramps 0.05 cycles long at each end of the swing window.
  w = lambda x: clock.linear_swing_weight(x, 0.5, 0.2)
  assert w(0.49) == 0.0
  assert w(0.525) == pytest.approx(0.5)
  assert w(0.55) == pytest.approx(1.0)
  assert w(0.975) == pytest.approx(0.5)
  c = clock.Clock()
  for x in np.linspace(0, 0.999, 37):
    c.phase = x
    assert c.swing_weights(0.7)[0] == pytest.approx(float(clock.linear_swing_weight(x, 0.5, 0.7)))


def test_advance_speed_and_offset():
  c = clock.Clock()
  c.phase = 0.0
  c.advance(0.07)  # a tenth of the 0.7 s cycle
  assert c.phase == pytest.approx(0.1)
  c.advance(0.07, speed=1.5)
  assert c.phase == pytest.approx(0.25)
  c.phase_offset = 0.1
  np.testing.assert_allclose(c.leg_phases(), [0.25, 0.85])
  np.testing.assert_allclose(c.gait_observation(), [0.5, 0.5, 0.0, 0.6])
  obs = c.observation()
  np.testing.assert_allclose(obs[:2], [1.0, 0.0], atol=1e-12)
