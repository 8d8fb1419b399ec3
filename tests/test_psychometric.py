"""Affordance-function fits, thresholds, intervals and the lab's 67 % rule, with known answers."""
import math

import numpy as np
import pytest
from scipy import optimize, stats

from protocols.analysis import psychometric as ps

TRUE = ps.Params(midpoint=0.45, width=0.1, lapse=0.05)
LEVELS = np.linspace(0.0, 1.0, 21)
PER_LEVEL = np.full(LEVELS.size, 20)


def _draw(params, seed, levels=LEVELS, per_level=PER_LEVEL):
  k = np.random.default_rng(seed).binomial(per_level, params.success(levels))
  return ps.Counts(levels, per_level, k)


def _counts(table):
  """Counts from {difficulty: (successes, trials)}."""
  d = sorted(table)
  return ps.Counts(np.array(d), np.array([table[x][1] for x in d]),
                   np.array([table[x][0] for x in d]))


def test_thresholds_of_a_known_function_by_hand():
  no_lapse = ps.Params(0.5, 0.1, 0.0)
  assert no_lapse.difficulty_at(0.5) == pytest.approx(0.5)
  # 1 - Phi(z) = 2/3 at z = -0.430727
  assert no_lapse.difficulty_at(2 / 3) == pytest.approx(0.5 - 0.1 * 0.4307273, abs=1e-6)
  # With lapse 0.2 the Gaussian part must be 5/6: z = Phi^-1(1/6) = -0.967422.
  lapse = ps.Params(0.5, 0.1, 0.2)
  assert lapse.difficulty_at(2 / 3) == pytest.approx(0.5 - 0.0967422, abs=1e-6)
  assert lapse.success(lapse.difficulty_at(2 / 3)) == pytest.approx(2 / 3)
  assert ps.Params(0.5, 0.1, 0.4).difficulty_at(2 / 3) == -math.inf  # never reaches 2/3
  assert no_lapse.slope == pytest.approx(-1 / (0.1 * math.sqrt(2 * math.pi)))
  with pytest.raises(ValueError, match="probability"):
    no_lapse.difficulty_at(1.0)


def test_the_likelihood_gradient_is_right():
  counts = _draw(TRUE, 0)
  d, n, k = LEVELS, PER_LEVEL.astype(float), counts.successes.astype(float)
  likelihood = ps._negative_log_likelihood  # pylint: disable=protected-access
  value = lambda t: likelihood(t, d, n, k)[0]
  gradient = lambda t: likelihood(t, d, n, k)[1]
  points = ([0.4, math.log(0.12), 0.03], [0.7, math.log(0.3), 0.2], [0.2, math.log(0.05), 0.1])
  for theta in map(np.array, points):
    assert optimize.check_grad(value, gradient, theta) < 1e-4 * np.linalg.norm(gradient(theta))


def test_the_fit_finds_the_maximum_of_noiseless_data():
  n = np.full(LEVELS.size, 100000)
  counts = ps.Counts(LEVELS, n, np.round(n * TRUE.success(LEVELS)).astype(int))
  params, deviance = ps.fit(counts)
  assert params.midpoint == pytest.approx(0.45, abs=1e-3)
  assert params.width == pytest.approx(0.1, abs=1e-3)
  assert params.lapse == pytest.approx(0.05, abs=1e-3)
  assert deviance < 1.0


def test_outcomes_drawn_from_a_known_function_give_it_back_within_the_intervals():
  analysis = ps.analyse(_draw(TRUE, 0), bootstrap=200, seed=(1,))
  assert analysis.status == "fitted" and analysis.note == ""
  fifty, two_thirds = analysis.thresholds
  assert fifty.criterion == 0.5 and two_thirds.criterion == pytest.approx(2 / 3)
  for threshold in (fifty, two_thirds):
    assert threshold.status == "ok"
    assert threshold.lo <= TRUE.difficulty_at(threshold.criterion) <= threshold.hi
    assert threshold.lo <= threshold.difficulty <= threshold.hi
  assert analysis.width.lo <= TRUE.width <= analysis.width.hi
  assert analysis.slope.lo <= TRUE.slope <= analysis.slope.hi
  assert analysis.lapse.lo <= TRUE.lapse <= analysis.lapse.hi
  assert two_thirds.difficulty < fifty.difficulty  # success falls with difficulty
  assert analysis.deviance_df == LEVELS.size - 3 and analysis.deviance_p > 0.05


@pytest.mark.slow
def test_intervals_cover_the_truth_most_of_the_time():
  covered = [ps.analyse(_draw(TRUE, seed), bootstrap=100, seed=(seed,)).thresholds[0]
             for seed in range(10)]
  assert sum(t.lo <= 0.45 <= t.hi for t in covered) >= 8  # 95 % intervals, 10 data sets


def test_the_bootstrap_is_seeded():
  counts = _draw(TRUE, 3)
  a = ps.analyse(counts, bootstrap=50, seed=(7, 1))
  assert a == ps.analyse(counts, bootstrap=50, seed=(7, 1))
  assert a.thresholds != ps.analyse(counts, bootstrap=50, seed=(8, 1)).thresholds


def test_the_goodness_of_fit_flags_success_that_rises_with_difficulty():
  rates = np.linspace(0.05, 0.95, LEVELS.size)
  rising = ps.Counts(LEVELS, PER_LEVEL, np.round(PER_LEVEL * rates).astype(int))
  analysis = ps.analyse(rising, bootstrap=100)
  assert analysis.deviance_p < 0.05 and "poor fit" in analysis.note


@pytest.mark.parametrize("successes, status, where", [
    (PER_LEVEL, "no_failures", "above_range"),
    (np.zeros(21, int), "no_successes", "below_range"),
])
def test_all_successes_or_all_failures_are_beyond_the_range_not_numbers(successes, status, where):
  analysis = ps.analyse(ps.Counts(LEVELS, PER_LEVEL, successes), bootstrap=10)
  assert analysis.status == status and analysis.params is None
  for threshold in analysis.thresholds:
    assert threshold.status == where and math.isnan(threshold.difficulty)
    assert "every threshold" in threshold.note


def test_too_few_levels_is_no_fit():
  analysis = ps.analyse(_counts({0.0: (5, 5), 0.5: (1, 5)}), bootstrap=10)
  assert analysis.status == "too_few_levels" and analysis.params is None
  assert all(t.status == "no_fit" and math.isnan(t.difficulty) for t in analysis.thresholds)


def test_a_perfect_step_gets_the_gap_as_its_interval():
  analysis = ps.analyse(_counts({0.0: (3, 3), 0.1: (3, 3), 0.2: (3, 3), 0.3: (0, 3),
                                 0.4: (0, 3)}), bootstrap=20)
  assert analysis.status == "step" and math.isnan(analysis.width.estimate)
  for threshold in analysis.thresholds:
    assert threshold.status == "ok" and 0.2 < threshold.difficulty < 0.3
    assert (threshold.lo, threshold.hi) == (pytest.approx(0.2), pytest.approx(0.3))


def test_a_threshold_beyond_the_tested_range_is_flagged_with_open_intervals():
  strong = _draw(ps.Params(1.2, 0.1, 0.02), 1)  # fails now and then, never crosses 50 %
  assert 0 < strong.num_successes < strong.num_trials
  for threshold in ps.analyse(strong, bootstrap=50).thresholds:
    assert threshold.status == "above_range" and math.isnan(threshold.difficulty)
    assert threshold.hi == math.inf
  lapsing = _draw(ps.Params(0.5, 0.1, 0.45), 2)  # a lapse that keeps success under 2/3
  fifty, two_thirds = ps.analyse(lapsing, bootstrap=50).thresholds
  assert two_thirds.status == "below_range" and "lapse" in two_thirds.note
  assert fifty.status in ("ok", "below_range")


def test_counts_pool_trials_and_refuse_bad_tables():
  counts = ps.Counts.from_trials([0.1, 0.0, 0.1, 0.1 + 1e-12], [True, True, False, True])
  assert list(counts.difficulty) == [0.0, 0.1]
  assert list(counts.trials) == [1, 3] and list(counts.successes) == [1, 2]
  with pytest.raises(ValueError, match="increasing"):
    ps.Counts(np.array([0.2, 0.1]), np.array([1, 1]), np.array([0, 0]))
  with pytest.raises(ValueError, match="successes"):
    ps.Counts(np.array([0.1]), np.array([2]), np.array([3]))
  with pytest.raises(ValueError, match="no trials"):
    ps.analyse(ps.Counts(np.array([]), np.array([], int), np.array([], int)))


# --- The lab's 67 % criterion on hand-made tables. ------------------------------------

@pytest.mark.parametrize("table, status, difficulty", [
    # The hardest level with >= 2/3 (2 of 3 counts), the next harder under it.
    ({0.0: (3, 3), 0.1: (3, 3), 0.2: (2, 3), 0.3: (1, 3), 0.4: (0, 3)}, "met", 0.2),
    # Not monotone: the hardest level with >= 2/3 is 0.3, whatever 0.2 did.
    ({0.0: (3, 3), 0.1: (2, 3), 0.2: (1, 3), 0.3: (2, 3), 0.4: (0, 3)}, "met", 0.3),
    # 5 of 8 is 62.5 %: under; 0.1 is the threshold.
    ({0.0: (8, 8), 0.1: (6, 8), 0.2: (5, 8), 0.3: (0, 8)}, "met", 0.1),
    # The next harder level has too few trials to say.
    ({0.0: (3, 3), 0.1: (2, 3), 0.2: (0, 2)}, "undetermined", math.nan),
    # A harder level with >= 2/3 but too few trials does not count.
    ({0.0: (3, 3), 0.1: (0, 3), 0.2: (1, 1)}, "met", 0.0),
    ({0.0: (3, 3), 0.5: (3, 3), 1.0: (2, 3)}, "above_range", math.nan),
    ({0.0: (1, 3), 0.1: (0, 3)}, "below_range", math.nan),
    ({0.0: (1, 2), 0.1: (0, 3)}, "undetermined", math.nan),
])
def test_the_67_percent_rule_gives_the_hand_computed_answer(table, status, difficulty):
  result = ps.rule_threshold(_counts(table))
  assert result.status == status
  assert result.difficulty == pytest.approx(difficulty, nan_ok=True)


def test_the_rule_with_an_increment_needs_the_adjacent_level():
  coarse = _counts({0.0: (3, 3), 0.1: (0, 3)})
  assert ps.rule_threshold(coarse).status == "met"
  assert ps.rule_threshold(coarse, increment=0.02).status == "undetermined"
  fine = _counts({0.0: (3, 3), 0.1: (3, 3), 0.12: (0, 3), 0.2: (0, 1)})
  result = ps.rule_threshold(fine, increment=0.02)
  assert (result.status, result.difficulty) == ("met", pytest.approx(0.1))


def test_the_criterion_is_compared_exactly():
  table = _counts({0.0: (2, 3), 0.1: (0, 3)})
  assert ps.rule_threshold(table, criterion=2 / 3).status == "met"
  assert ps.rule_threshold(table, criterion=0.67).status == "below_range"  # 2/3 < 67/100
  assert ps.rule_threshold(table, min_trials=4).status == "undetermined"


def test_the_fitted_67_percent_point_is_where_predicted_success_is_two_thirds():
  analysis = ps.analyse(_draw(TRUE, 4), bootstrap=20)
  two_thirds = analysis.thresholds[1]
  assert analysis.params.success(two_thirds.difficulty) == pytest.approx(2 / 3)
  z = stats.norm.ppf(1 - (2 / 3) / (1 - analysis.params.lapse))
  assert two_thirds.difficulty == pytest.approx(analysis.params.midpoint
                                                + analysis.params.width * z)
