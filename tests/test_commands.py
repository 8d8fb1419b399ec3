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


def test_curriculum_ranges_and_modes():
  ranges = commands.CommandRanges.from_dict(
      {"forward": [0.3, 1.2], "modes": {"stand": 0.25, "walk": 0.75}})
  assert ranges.mode_probabilities == (0.25, 0.0, 0.75, 0.0, 0.0)
  sampler = commands.CommandSampler(ranges)
  rng = np.random.RandomState(2)
  seen = {m: 0 for m in commands.MODES}
  for _ in range(2000):
    sampler.reset(rng)
    seen[sampler.mode] += 1
    c = sampler.command
    if sampler.mode == "walk":
      assert 0.3 <= c[0] <= 1.2 and c[2] == 0
  assert seen["turn_in_place"] == seen["sidestep"] == seen["walk_and_turn"] == 0
  assert seen["stand"] / 2000 == pytest.approx(0.25, abs=0.04)
  # The dict round-trips.
  assert commands.CommandRanges.from_dict(ranges.to_dict()) == ranges


def test_default_ranges_round_trip_and_keep_the_default_draws():
  ranges = commands.CommandRanges.from_dict({})
  assert ranges == commands.CommandRanges()
  assert ranges.mode_probabilities == commands.MODE_PROBABILITIES


@pytest.mark.parametrize("spec, match", [
    ({"forward": [1.0, 0.5]}, "low <= high"),
    ({"forward": 3}, "pair"),
    ({"modes": {"stand": 0.5}}, "summing to 1"),
    ({"modes": {"run": 1.0}}, "modes must map"),
    ({"speed": [0, 1]}, "unknown command range"),
    ({"resample_steps": [10, 5]}, "resample_steps"),
    ("fast", "must be a dict"),
])
def test_bad_ranges_are_refused(spec, match):
  with pytest.raises(ValueError, match=match):
    commands.CommandRanges.from_dict(spec)
