"""Affordance functions: success against difficulty, fitted by maximum likelihood.

The model (a decreasing cumulative Gaussian with a lapse rate, guess rate 0):

  P(success | d) = (1 - lapse) * (1 - Phi((d - midpoint) / width))

midpoint is where the Gaussian part is at one half; width (its sigma, in
difficulty units) is the variability of Franchak & Adolph's affordance
functions; lapse is the rate of failures on levels that are easy
(infant data have many: ../shared/reference/infant_methods.md, section 2.4,
item 4). The fit maximises the binomial likelihood of the per-level counts:
a coarse grid, then TNC (a bounded Newton method) from the grid's best
point, with midpoint within one tested span of the tested range, width from
a tenth of the finest level spacing to twice the span, lapse in
[0, MAX_LAPSE].

Thresholds are read off the fitted function (with its lapse), so they mean
what the infant papers mean by them, observed success rates:
  50 %: the difficulty where predicted success is 1/2 (Ishak, Adolph & Lin
    2008: the smallest opening fitted through on 50 % of trials; section 2.4,
    item 2).
  67 %: the difficulty where predicted success is 2/3. The Adolph lab's
    67 % criterion is defined on observed rates, not on a fit (section 2.4,
    item 1):
    the threshold is the hardest increment at which the infant succeeded on
    at least 2/3 of its trials, with success under 2/3 at the next harder
    increment and at least a few trials at each; `rule_threshold` applies
    exactly that rule to a table of counts.
A threshold outside the tested range [easiest, hardest level with trials]
is not reported as a number: its status says 'below_range' (success is under
the criterion already at the easiest level tested, including when the lapse
keeps it from ever reaching it) or 'above_range' (still at or above it at the
hardest level tested).

Intervals are 95 % percentile intervals of a parametric bootstrap (Wichmann &
Hill 2001; as the Escalator toolbox does, section 2.4, item 3): `bootstrap`
data sets are drawn from the fitted function at the tested levels and trial counts, and
refitted. A resampled threshold beyond the tested range counts as -inf or
+inf, so an interval limit of -inf / inf says "beyond the tested range".
The levels are treated as fixed, which is exact for a sweep and an
approximation for a staircase (whose levels depend on its outcomes).
Degenerate data get no number that looks like an estimate: all successes or
all failures are not fitted (every threshold is above / below the range);
fewer than MIN_LEVELS levels are not fitted; outcomes that separate
perfectly between two adjacent levels give a step whose thresholds' intervals
are widened to the gap between those levels (every resample is the same
step, so the bootstrap alone would give a falsely narrow interval) and whose
width and slope are reported as unresolved.
Goodness of fit is the deviance (twice the log-likelihood ratio of the
saturated model, one rate per level, to the fit) with its parametric-
bootstrap p-value: (1 + the number of resampled deviances at least as large)
/ (1 + bootstrap). A small p-value means the function does not describe the
data (for example success that rises with difficulty).
"""
import dataclasses
import fractions
import math
from typing import Optional, Tuple

import numpy as np
from scipy import optimize, special

MAX_LAPSE = 0.5
MIN_LEVELS = 3  # three parameters
CRITERIA = (0.5, 2.0 / 3.0)
RULE_MIN_TRIALS = 3  # "at least a few trials" (2 of 3 is the lab's 67 %)
LEVEL = 0.95
_GRID = dict(midpoints=41, widths=20, lapses=(0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.35, 0.5))


@dataclasses.dataclass(frozen=True)
class Counts:
  """Trials and successes per difficulty level (distinct, increasing)."""
  difficulty: np.ndarray
  trials: np.ndarray
  successes: np.ndarray

  def __post_init__(self):
    d, n, k = (np.asarray(a) for a in (self.difficulty, self.trials, self.successes))
    if not (d.ndim == n.ndim == k.ndim == 1 and d.size == n.size == k.size):
      raise ValueError("difficulty, trials and successes must be 1-D and of one length")
    if d.size and (not np.all(np.isfinite(d)) or np.any(np.diff(d) <= 0)):
      raise ValueError("difficulties must be finite, distinct and increasing")
    if np.any(n < 1) or np.any(k < 0) or np.any(k > n):
      raise ValueError("each level needs trials >= 1 and 0 <= successes <= trials")

  @classmethod
  def from_trials(cls, difficulties, successes):
    """Counts from one difficulty and one success flag per trial (levels
    pooled at 9 decimals, as protocols.figure pools them)."""
    d = np.round(np.asarray(difficulties, float), 9)
    s = np.asarray(successes, bool)
    if d.shape != s.shape or d.ndim != 1:
      raise ValueError("one difficulty per success flag")
    levels, index = np.unique(d, return_inverse=True)
    return cls(levels, np.bincount(index, minlength=levels.size),
               np.bincount(index, weights=s, minlength=levels.size).astype(int))

  @property
  def num_levels(self):
    return int(np.asarray(self.difficulty).size)

  @property
  def num_trials(self):
    return int(np.sum(self.trials))

  @property
  def num_successes(self):
    return int(np.sum(self.successes))

  @property
  def tested_range(self):
    return float(self.difficulty[0]), float(self.difficulty[-1])


@dataclasses.dataclass(frozen=True)
class Params:
  """One affordance function (see the module for the model)."""
  midpoint: float
  width: float
  lapse: float

  def success(self, difficulty):
    """Predicted success probability at `difficulty` (array-like)."""
    z = (np.asarray(difficulty, float) - self.midpoint) / self.width
    return (1.0 - self.lapse) * special.ndtr(-z)

  def difficulty_at(self, p):
    """The difficulty where predicted success is p; -inf where the lapse
    keeps success below p everywhere."""
    return _difficulty_at(p, self.midpoint, self.width, self.lapse)

  @property
  def slope(self):
    """The steepest slope of the function, dP/dd at the midpoint (< 0)."""
    return float(_slope(self.width, self.lapse))


def _difficulty_at(p, midpoint, width, lapse):
  if not 0.0 < p < 1.0:
    raise ValueError(f"a criterion is a probability in (0, 1), got {p}")
  midpoint, width, lapse = np.broadcast_arrays(*(np.asarray(a, float)
                                                 for a in (midpoint, width, lapse)))
  with np.errstate(divide="ignore", invalid="ignore"):
    gaussian = 1.0 - p / (1.0 - lapse)  # the Gaussian part's value there
    d = midpoint + width * special.ndtri(np.clip(gaussian, 0.0, 1.0))
  d = np.where(gaussian <= 0.0, -np.inf, d)
  return d.item() if d.ndim == 0 else d


def _slope(width, lapse):
  return -(1.0 - np.asarray(lapse)) / (np.asarray(width) * math.sqrt(2.0 * math.pi))


# --- Likelihood and fitting. -------------------------------------------------

def _log_probabilities(d, midpoint, log_width, lapse):
  """log P(success), log P(failure) and the pieces of their gradients."""
  z = (d - midpoint) / np.exp(log_width)
  log_q = special.log_ndtr(-z)  # log (1 - Phi(z))
  log_keep = np.log1p(-lapse)
  log_p = log_keep + log_q
  with np.errstate(divide="ignore"):
    log_fail = np.logaddexp(np.log(lapse), log_keep + special.log_ndtr(z))
  return z, log_q, log_p, log_fail


def _negative_log_likelihood(theta, d, n, k):
  midpoint, log_width, lapse = theta
  width = math.exp(log_width)
  z, log_q, log_p, log_fail = _log_probabilities(d, midpoint, log_width, lapse)
  value = -np.sum(k * log_p + (n - k) * log_fail)
  log_phi = -0.5 * z * z - 0.5 * math.log(2 * math.pi)
  mills = np.exp(log_phi - log_q)  # phi / (1 - Phi): d log P(success) / dz, negated
  fail_ratio = _times_exp(n - k, math.log1p(-lapse) + log_phi - log_fail)
  # d/dz of log P(success) is -mills and of log P(failure) is (1 - lapse)
  # phi / P(failure); dz/dmidpoint = -1 / width, dz/dlog_width = -z.
  by_z = -k * mills + fail_ratio
  gradient = np.array([
      -np.sum(by_z * (-1.0 / width)),
      -np.sum(by_z * (-z)),
      -np.sum(-k / (1.0 - lapse) + _times_exp(n - k, log_q - log_fail)),
  ])
  return value, gradient


def _times_exp(count, log_value):
  """count * exp(log_value), 0 where count is 0 and capped where the
  exponential would overflow (a failure where the model all but rules one
  out: the gradient is huge, not infinite)."""
  return np.where(count > 0, count * np.exp(np.minimum(log_value, 700.0)), 0.0)


def _bounds(counts):
  d = np.asarray(counts.difficulty, float)
  span = d[-1] - d[0]
  finest = np.min(np.diff(d))
  return ((d[0] - span, d[-1] + span), (math.log(finest / 10), math.log(2 * span)),
          (0.0, MAX_LAPSE))


def _grid(counts):
  (m_lo, m_hi), (w_lo, w_hi), _ = _bounds(counts)
  m, w, lapse = np.meshgrid(np.linspace(m_lo, m_hi, _GRID["midpoints"]),
                            np.linspace(w_lo, w_hi, _GRID["widths"]),
                            np.array(_GRID["lapses"]), indexing="ij")
  return np.stack([m.ravel(), w.ravel(), lapse.ravel()], axis=1)


def _saturated_log_likelihood(n, k):
  return special.xlogy(k, k / n) + special.xlogy(n - k, (n - k) / n)


def fit_many(counts, successes):
  """Maximum-likelihood fits of the same levels and trial counts with
  several sets of successes (B, L); returns (Params arrays, deviances):
  midpoint, width, lapse and deviance, each of shape (B,).

  Raises:
    ValueError: with fewer than MIN_LEVELS levels.
  """
  if counts.num_levels < MIN_LEVELS:
    raise ValueError(f"a fit needs at least {MIN_LEVELS} levels, got {counts.num_levels}")
  d = np.asarray(counts.difficulty, float)
  n = np.asarray(counts.trials, float)
  k_all = np.atleast_2d(np.asarray(successes, float))
  grid = _grid(counts)
  _, _, log_p, log_fail = _log_probabilities(d[:, None], grid[:, 0], grid[:, 1], grid[:, 2])
  # Every data set against every grid point at once: two matrix products.
  log_fail = np.maximum(log_fail, -1e300)  # lapse 0 and far below: keep 0 * log finite
  grid_ll = k_all @ log_p + (n - k_all) @ log_fail
  bounds = _bounds(counts)
  out = np.empty((k_all.shape[0], 4))
  for b, k in enumerate(k_all):
    start = grid[int(np.argmax(grid_ll[b]))]
    # TNC, not L-BFGS-B: as fast alone, but L-BFGS-B's many tiny BLAS calls
    # run 30x slower when BLAS threads compete with busy cores.
    best = optimize.minimize(_negative_log_likelihood, start, args=(d, n, k), jac=True,
                             method="TNC", bounds=bounds)
    theta = best.x if best.fun <= -grid_ll[b].max() else start
    ll = -_negative_log_likelihood(theta, d, n, k)[0]
    out[b] = theta[0], math.exp(theta[1]), theta[2], 2 * (
        np.sum(_saturated_log_likelihood(n, k)) - ll)
  return out[:, 0], out[:, 1], out[:, 2], np.maximum(out[:, 3], 0.0)


def fit(counts):
  """The maximum-likelihood Params of `counts`, and the fit's deviance."""
  midpoint, width, lapse, deviance = fit_many(counts, np.asarray(counts.successes)[None])
  return Params(float(midpoint[0]), float(width[0]), float(lapse[0])), float(deviance[0])


# --- The analysis of one controller on one procedure. ------------------------

@dataclasses.dataclass(frozen=True)
class Threshold:
  """One criterion's threshold. status: 'ok' (difficulty is the estimate),
  'below_range' / 'above_range' (see the module; difficulty is NaN) or
  'no_fit'. lo, hi: the interval; +-inf is beyond the tested range."""
  criterion: float
  status: str
  difficulty: float
  lo: float
  hi: float
  note: str


@dataclasses.dataclass(frozen=True)
class Interval:
  estimate: float
  lo: float
  hi: float


@dataclasses.dataclass(frozen=True)
class Analysis:
  """A fitted affordance function with intervals, or why there is none.

  status: 'fitted'; 'step' (outcomes separate perfectly between two
  levels: the thresholds' intervals span that gap, width and slope are NaN);
  or, with params None and NaN intervals, 'no_failures', 'no_successes'
  (the thresholds are above / below the tested range) or 'too_few_levels'.
  note: the step, or a poor fit (deviance p < 0.05), in words.
  """
  counts: Counts
  status: str
  note: str
  params: Optional[Params]
  thresholds: Tuple[Threshold, ...]
  width: Interval
  lapse: Interval
  slope: Interval
  deviance: float
  deviance_df: int
  deviance_p: float
  bootstrap: int
  seed: Tuple[int, ...]


def _censor(d, lo, hi):
  d = np.asarray(d, float)
  return np.where(d < lo, -np.inf, np.where(d > hi, np.inf, d))


def _percentiles(values, level):
  tail = (1.0 - level) / 2.0
  # No interpolation: limits may be infinite (beyond the tested range).
  lo, hi = np.quantile(np.asarray(values, float), [tail, 1.0 - tail], method="inverted_cdf")
  return float(lo), float(hi)


def _step_interval(counts, estimate, lo, hi):
  """Widens an interval to the untested gap that holds a step's threshold.

  With outcomes that separate perfectly between two tested levels the fit
  is a step somewhere in the gap and every resample is the same, so the
  bootstrap interval is empty of meaning: the data only say "in the gap".
  """
  d = np.asarray(counts.difficulty, float)
  below = d[d <= estimate].max(initial=d[0])
  above = d[d >= estimate].min(initial=d[-1])
  note = (f"a step between d={_fmt(below)} and d={_fmt(above)}: the interval spans that "
          "untested gap")
  return min(lo, float(below)), max(hi, float(above)), note


def _fmt(d):
  return f"{d:.3g}"


def _unfitted(counts, status, note, criteria, seed):
  nan = Interval(math.nan, math.nan, math.nan)
  where = {"no_failures": "above_range", "no_successes": "below_range"}.get(status, "no_fit")
  thresholds = tuple(Threshold(p, where, math.nan, math.nan, math.nan, note) for p in criteria)
  return Analysis(counts, status, note, None, thresholds, nan, nan, nan, math.nan, 0, math.nan,
                  0, tuple(seed))


def analyse(counts, criteria=CRITERIA, bootstrap=1000, seed=(0,), level=LEVEL):
  """Fits `counts` and bootstraps thresholds at `criteria` (see the module).

  seed: integers for numpy's SeedSequence; the same seed and data give the
  same intervals in any process.
  Raises:
    ValueError: for no trials, bootstrap < 1, or a criterion outside (0, 1).
  """
  seed = tuple(int(s) for s in np.atleast_1d(seed))
  if counts.num_trials == 0:
    raise ValueError("no trials to analyse")
  if bootstrap < 1:
    raise ValueError("bootstrap must be at least 1")
  for p in criteria:
    if not 0.0 < p < 1.0:
      raise ValueError(f"a criterion is a probability in (0, 1), got {p}")
  lo_d, hi_d = counts.tested_range
  if counts.num_successes == counts.num_trials:
    return _unfitted(counts, "no_failures", f"no failures up to the hardest level tested "
                     f"(d={_fmt(hi_d)}): every threshold is beyond it", criteria, seed)
  if counts.num_successes == 0:
    return _unfitted(counts, "no_successes", f"no successes from the easiest level tested "
                     f"(d={_fmt(lo_d)}): every threshold is below it", criteria, seed)
  if counts.num_levels < MIN_LEVELS:
    return _unfitted(counts, "too_few_levels", f"{counts.num_levels} level(s) tested; a fit "
                     f"needs {MIN_LEVELS}", criteria, seed)
  params, deviance = fit(counts)
  rng = np.random.default_rng(np.random.SeedSequence(seed))
  p_hat = params.success(counts.difficulty)
  resampled = rng.binomial(np.asarray(counts.trials)[None, :], p_hat[None, :],
                           size=(bootstrap, counts.num_levels))
  midpoints, widths, lapses, deviances = fit_many(counts, resampled)
  # Outcomes that separate perfectly between two levels: the fit is a step
  # (width at its bound) and its width and slope are not resolved.
  step = params.width <= 1.5 * math.exp(_bounds(counts)[1][0])
  thresholds = tuple(
      _threshold(counts, params, p, _difficulty_at(p, midpoints, widths, lapses), level, step)
      for p in criteria)
  df = counts.num_levels - 3
  p_value = (1 + int(np.sum(deviances >= deviance - 1e-9))) / (1 + bootstrap)
  notes = []
  if step:
    notes.append("a step: width and slope are steeper than the tested levels can resolve")
  if p_value < 0.05:
    notes.append(f"poor fit: deviance {deviance:.3g} on {df} df, p = {p_value:.3g}")
  nan = Interval(math.nan, math.nan, math.nan)
  return Analysis(
      counts, "step" if step else "fitted", "; ".join(notes), params, thresholds,
      nan if step else Interval(params.width, *_percentiles(widths, level)),
      Interval(params.lapse, *_percentiles(lapses, level)),
      nan if step else Interval(params.slope, *_percentiles(_slope(widths, lapses), level)),
      deviance, df, p_value, bootstrap, seed)


def _threshold(counts, params, p, resampled, level, step):
  """The Threshold at criterion p from the fit and its resampled values."""
  lo_d, hi_d = counts.tested_range
  estimate = params.difficulty_at(p)
  lo, hi = _percentiles(_censor(resampled, lo_d, hi_d), level)
  if estimate < lo_d:
    note = (f"predicted success is under {p:.0%} already at the easiest level tested "
            f"(d={_fmt(lo_d)})")
    if estimate == -np.inf:
      note += f"; the lapse {params.lapse:.2f} keeps it under {p:.0%} everywhere"
    return Threshold(p, "below_range", math.nan, lo, hi, note)
  if estimate > hi_d:
    return Threshold(p, "above_range", math.nan, lo, hi, f"predicted success is still at "
                     f"least {p:.0%} at the hardest level tested (d={_fmt(hi_d)})")
  note = ""
  if step:
    lo, hi, note = _step_interval(counts, estimate, lo, hi)
  return Threshold(p, "ok", float(estimate), lo, hi, note)


# --- The infant labs' rule on observed rates. ------------------------------------

@dataclasses.dataclass(frozen=True)
class RuleResult:
  """status: 'met' (difficulty is the threshold), 'above_range',
  'below_range' or 'undetermined' (not enough trials to say); see
  rule_threshold."""
  status: str
  difficulty: float
  note: str


def _reaches(successes, trials, criterion):
  """successes / trials >= criterion, exactly (2 of 3 reaches 2/3)."""
  ratio = fractions.Fraction(criterion).limit_denominator(1000)
  return np.asarray(successes) * ratio.denominator >= ratio.numerator * np.asarray(trials)


def rule_threshold(counts, criterion=2.0 / 3.0, min_trials=RULE_MIN_TRIALS, increment=None):
  """The Adolph lab's criterion on observed rates (infant_methods.md 2.4, item 1).

  The threshold is the hardest level with at least `min_trials` trials and
  a success rate of at least `criterion`, provided that the next harder
  level also has at least `min_trials` trials, with a rate under it. The
  next harder level is the next level tested, or, with `increment`, the
  level exactly `increment` harder (a staircase's smallest step), which
  must have been tested. The criterion is compared exactly: 0.6667 or 2/3
  is met by 2 successes of 3 (limit_denominator(1000) of the float).

  Returns 'met' with the difficulty, or NaN with 'above_range' (the
  hardest level tested meets it), 'below_range' (no level meets it and the
  easiest level tested has min_trials trials under it) or 'undetermined'.
  """
  d = np.asarray(counts.difficulty, float)
  n, k = np.asarray(counts.trials), np.asarray(counts.successes)
  if d.size == 0:
    return RuleResult("undetermined", math.nan, "no trials")
  established = n >= min_trials
  good = np.flatnonzero(established & _reaches(k, n, criterion))
  if good.size == 0:
    if established[0]:
      return RuleResult("below_range", math.nan, f"under {criterion:.0%} at the easiest level "
                        f"tested (d={_fmt(d[0])}, {k[0]}/{n[0]})")
    return RuleResult("undetermined", math.nan, f"no level has {min_trials} trials with "
                      f"at least {criterion:.0%} successes")
  best = int(good[-1])
  if best == d.size - 1:
    return RuleResult("above_range", math.nan, f"at least {criterion:.0%} at the hardest "
                      f"level tested (d={_fmt(d[best])}, {k[best]}/{n[best]})")
  if increment is None:
    harder = best + 1
  else:
    matches = np.flatnonzero(np.isclose(d, d[best] + increment, rtol=0, atol=1e-9))
    if matches.size == 0:
      return RuleResult("undetermined", math.nan, f"the next harder increment "
                        f"(d={_fmt(d[best] + increment)}) is untested")
    harder = int(matches[0])
  if not established[harder]:
    return RuleResult("undetermined", math.nan, f"the next harder level (d={_fmt(d[harder])}) "
                      f"has {n[harder]} trial(s), fewer than {min_trials}")
  # The hardest good level is `best`, so an established harder one is under.
  return RuleResult("met", float(d[best]), f"{k[best]}/{n[best]} at d={_fmt(d[best])}, "
                    f"{k[harder]}/{n[harder]} at d={_fmt(d[harder])}")
