import numpy as np
import pytest

from cassie_suite.tasks import commands


def test_modes_and_ranges():
  sampler = commands.CommandSampler()
  rng = np.random.RandomState(0)
  seen = {m: 0 for m in commands.MODES}
  for _ in range(2000):
    sampler.reset(rng)
    c = sampler.command
    seen[sampler.mode] += 1
    assert -0.5 <= c[0] <= 1.5 and -0.3 <= c[1] <= 0.3 and -0.4 <= c[2] <= 0.4
    assert np.all((c == 0) | (np.abs(c) > 0.1))
    if sampler.mode == "stand":
      assert np.all(c == 0)
    if sampler.mode == "walk":
      assert c[2] == 0
  for mode, p in zip(commands.MODES, commands.MODE_PROBABILITIES):
    assert seen[mode] / 2000 == pytest.approx(p, abs=0.04)


def test_redraw_period_and_fixed_command():
  sampler = commands.CommandSampler()
  rng = np.random.RandomState(1)
  sampler.reset(rng)
  period = sampler._period
  assert 50 <= period < 250
  first = sampler.command.copy()
  sampler.step(period - 1, rng)
  np.testing.assert_array_equal(sampler.command, first)
  fixed = commands.CommandSampler(fixed=(0.8, 0, 0))
  fixed.reset(rng)
  fixed.step(period, rng)
  np.testing.assert_array_equal(fixed.command, [0.8, 0, 0])
  with pytest.raises(ValueError, match="three finite"):
    commands.CommandSampler(fixed=(0.8, 0))
