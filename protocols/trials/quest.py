"""QUEST+ (Watson 2017), by the `questplus` package, as a second adaptive procedure.

  python -m protocols.run slopes --procedure quest [--levels 101] [--trials 40] ...
  (needs the quest extra: pip install -e ".[quest]")

The staircase (protocols.trials.staircase) moves by rules; QUEST+ keeps a posterior
over the affordance function's parameters and runs each next trial where
the expected entropy of that posterior after the outcome is lowest. It
stops when the budget (--trials, default 40) is spent and reports the
thresholds at the project's criteria (psychometric.CRITERIA: 50 % and the
Adolph lab's 67 %) from the posterior.

The function is ours (protocols.analysis.psychometric), not an approximation of it.
Ours is P(success | d) = (1 - lapse) * (1 - Phi((d - midpoint) / width)),
so P(failure | d) = lapse + (1 - lapse) * Phi((d - midpoint) / width):
questplus's 'norm_cdf', gamma + (1 - gamma - delta) * Phi((x - mean) / sd),
with x = difficulty on a linear scale, mean = midpoint, sd = width, its
lower asymptote gamma = our lapse and its lapse rate delta = 0 (our guess
rate: at an impossible difficulty a trial always fails). Its outcome
domain is therefore ('failure', 'success'): questplus gives the probability
of the first outcome. 'norm_cdf_2' ties the two asymptotes together and the
Weibull is another shape (and needs difficulty > 0), so neither matches.

The parameter domain (Domain; the manifest records it) and its prior:
  midpoint  -0.5 .. 1.5 in 81 steps of 0.025, uniform. The study's sweeps
            fit midpoints from -0.77 to 1.06 (study/thresholds.csv), and a
            controller that never fails on the grid needs room beyond 1.
  width     0.01 .. 1.0, 12 values log-spaced, uniform over them (a
            log-uniform prior: no scale preferred). 0.01 is one level of the
            grid, a step; the study's fitted widths are 0.07 .. 0.78.
  lapse     0, 0.05, 0.2 with prior weights 4, 2, 1. Every study fit has a
            lapse under 0.01, and 40 trials cannot tell small lapses apart:
            the lapse is there so that one fall on easy ground does not drag
            the function down, and a prior on small lapses keeps its
            posterior mass from pulling the 67 % point down for nothing.
            Three values do that as well as five in simulation (40 trials on
            the study's shallow slope / drop-off functions: RMS error of the
            67 % point 0.09 against 0.12, 6 runs each of 3 functions) at 3/5
            of the cost. Up to 0.2 keeps the 67 % point defined everywhere
            (a lapse of 1/3 or more never reaches it).
Stimuli: the grid's difficulties (default GRID_LEVELS, the study's 101);
selection by minimum expected entropy ('min_entropy'), which is
deterministic: the same outcomes always give the same trials.

Thresholds from the posterior: every grid point of the parameter domain
has its own threshold (psychometric.Params.difficulty_at); the estimate is
their posterior mean, and the interval the central 95 % of their posterior
(psychometric.LEVEL), a credible interval. The parameters' posterior means
(questplus's 'mean' estimate) are reported beside them. A threshold off
the grid [0, 1] (easier than the easiest level, or harder than the hardest,
that QUEST+ could run) is not given as a number: its status is
'below_range' / 'above_range', and interval limits beyond the grid are
-inf / inf. (A fit censors at the tested range instead; QUEST+ runs its
trials near the threshold by design, so its tested range is narrow, and
its posterior, prior included, speaks for the whole grid.)

Identity and resuming, as the staircase's: a Procedure named NAME + SUFFIX
('slopes_quest'), so its rows, keys and seeds never collide with a sweep's
or a staircase's. A trial's trial_index is how many trials that level had
before it, so the sequence is a function of the outcomes: `restore`
replays trials.csv through QUEST+ and the first trial it does not find is
the next to run; recorded trials a replay does not reach are refused.
Trials run one after another, so --workers does not apply.
"""
import dataclasses
import importlib
import math
import os
from typing import List, Tuple

import numpy as np

from protocols.trials import procedures, tables
from protocols.analysis import psychometric
from protocols.trials import sweep

SUFFIX = "_quest"
GRID_LEVELS = 101
DEFAULT_BUDGET = 40
OUTCOMES = ("failure", "success")  # questplus's func gives P(first outcome)
GRID_RANGE = (0.0, 1.0)  # every procedure's difficulties span it (procedures.Procedure)
INSTALL = 'pip install -e ".[quest]"'


def import_questplus():
  """The questplus module; an ImportError that says how to install it if missing."""
  try:
    return importlib.import_module("questplus")
  except ImportError as error:
    raise ImportError(f"--procedure quest needs the questplus package ({error}); install "
                      f"it with {INSTALL}") from None


@dataclasses.dataclass(frozen=True)
class Domain:
  """QUEST+'s parameter domain and prior (see the module for the choices)."""
  midpoint_lo: float = -0.5
  midpoint_hi: float = 1.5
  midpoints: int = 81
  width_lo: float = 0.01
  width_hi: float = 1.0
  widths: int = 12
  lapses: Tuple[float, ...] = (0.0, 0.05, 0.2)
  # Prior weights of the lapses: halving with each step up.
  lapse_prior: Tuple[float, ...] = (4.0, 2.0, 1.0)

  def __post_init__(self):
    if not (self.midpoint_lo < self.midpoint_hi and self.midpoints >= 2):
      raise ValueError("the midpoint domain needs midpoint_lo < midpoint_hi and 2+ values")
    if not (0.0 < self.width_lo < self.width_hi and self.widths >= 2):
      raise ValueError("the width domain needs 0 < width_lo < width_hi and 2+ values")
    lapses = np.asarray(self.lapses, float)
    if lapses.size < 1 or np.any(np.diff(lapses) <= 0) or not (lapses[0] >= 0 and lapses[-1] < 1):
      raise ValueError("lapses must be distinct, increasing and in [0, 1)")
    weights = np.asarray(self.lapse_prior, float)
    if weights.shape != lapses.shape or np.any(weights <= 0):
      raise ValueError("lapse_prior needs one positive weight per lapse")

  def param_domain(self):
    """questplus's param_domain for 'norm_cdf' (see the module)."""
    return dict(mean=np.linspace(self.midpoint_lo, self.midpoint_hi, self.midpoints),
                sd=np.geomspace(self.width_lo, self.width_hi, self.widths),
                lower_asymptote=np.asarray(self.lapses, float), lapse_rate=np.zeros(1))

  def prior(self):
    """Per-parameter prior weights (questplus multiplies them)."""
    return dict(mean=np.ones(self.midpoints), sd=np.ones(self.widths),
                lower_asymptote=np.asarray(self.lapse_prior, float), lapse_rate=np.ones(1))


def make_questplus(difficulties, domain=Domain()):
  """A fresh questplus.QuestPlus on stimuli `difficulties` (see the module)."""
  questplus = import_questplus()
  return questplus.QuestPlus(
      stim_domain=dict(intensity=np.asarray(difficulties, float)),
      param_domain=domain.param_domain(), outcome_domain=dict(response=list(OUTCOMES)),
      prior=domain.prior(), func="norm_cdf", stim_scale="linear",
      stim_selection_method="min_entropy", param_estimation_method="mean")


@dataclasses.dataclass(frozen=True)
class QuestProcedure(procedures.Procedure):
  """A procedure whose trials QUEST+ chooses; trials_per_level is its budget."""
  domain: Domain = Domain()

  def __post_init__(self):
    super().__post_init__()
    if self.num_levels < 2:
      raise ValueError("QUEST+ needs at least 2 levels")

  @property
  def budget(self):
    return self.trials_per_level


def procedure(name, levels=None, trials=None, domain=Domain()):
  """QUEST+ on the study's procedure `name` (procedures.NAMES): `levels`
  grid levels (default GRID_LEVELS), `trials` trials (default DEFAULT_BUDGET).

  Raises:
    ValueError: for an unknown name or fewer than 2 levels.
  """
  return procedures.adaptive(QuestProcedure, name, SUFFIX, levels or GRID_LEVELS,
                             trials or DEFAULT_BUDGET, domain=domain)


def is_quest(procedure_name):
  return procedure_name.endswith(SUFFIX)


# --- Thresholds from a posterior. --------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Estimate:
  """What a posterior says: thresholds (psychometric.Threshold, one per
  criterion) and the parameters' posterior means."""
  thresholds: Tuple[psychometric.Threshold, ...]
  midpoint: float
  width: float
  lapse: float


def _weighted_quantile(values, weights, q):
  """The smallest value whose posterior CDF reaches q (no interpolation:
  limits may be infinite, as psychometric's percentiles)."""
  order = np.argsort(values, kind="stable")
  cdf = np.cumsum(weights[order])
  return float(values[order][min(np.searchsorted(cdf, q * cdf[-1]), cdf.size - 1)])


def _threshold(posterior, p, level):
  """One criterion's Threshold from a posterior over (mean, sd, lapse, ...)."""
  grid = {name: posterior[name].values for name in posterior.dims}
  m, w, lapse = np.meshgrid(grid["mean"], grid["sd"], grid["lower_asymptote"], indexing="ij")
  # Posterior dims are mean, sd, lower_asymptote, lapse_rate (one value, 0).
  weights = posterior.transpose("mean", "sd", "lower_asymptote", "lapse_rate").values[..., 0]
  # Params broadcasts: one threshold per grid point (-inf where the lapse
  # keeps success under p everywhere).
  values = np.asarray(psychometric.Params(m, w, lapse).difficulty_at(p), float).ravel()
  weights = weights.ravel()
  live = weights > 0
  values, weights = values[live], weights[live] / weights[live].sum()
  estimate = float(np.sum(values * weights)) if np.all(np.isfinite(values)) else -math.inf
  lo_d, hi_d = GRID_RANGE
  censored = np.where(values < lo_d, -np.inf, np.where(values > hi_d, np.inf, values))
  tail = (1.0 - level) / 2.0
  lo, hi = (_weighted_quantile(censored, weights, q) for q in (tail, 1.0 - tail))
  if estimate < lo_d:
    return psychometric.Threshold(p, "below_range", math.nan, lo, hi, (
        f"the posterior puts {p:.0%} success below the grid's easiest level (d={lo_d:.3g}; "
        f"posterior mean {estimate:.3g})"))
  if estimate > hi_d:
    return psychometric.Threshold(p, "above_range", math.nan, lo, hi, (
        f"the posterior puts {p:.0%} success beyond the grid's hardest level "
        f"(d={hi_d:.3g}; posterior mean {estimate:.3g})"))
  return psychometric.Threshold(p, "ok", estimate, lo, hi, "")


def estimate(qp, criteria=psychometric.CRITERIA, level=psychometric.LEVEL):
  """The Estimate of QuestPlus `qp`."""
  means = qp.param_estimate
  return Estimate(tuple(_threshold(qp.posterior, p, level) for p in criteria),
                  float(means["mean"]), float(means["sd"]), float(means["lower_asymptote"]))


def posterior(difficulties, successes, domain=Domain()):
  """A QuestPlus updated with these trials, in any order (the posterior is a
  product); its stimuli are the distinct difficulties, so that trials pooled
  from any grid can be updated exactly on their own values."""
  difficulties = np.asarray(difficulties, float)
  qp = make_questplus(np.unique(difficulties), domain)
  for d, success in zip(difficulties, successes):
    qp.update(stim=dict(intensity=float(d)), outcome=dict(response=OUTCOMES[int(bool(success))]))
  return qp


def analyse(difficulties, successes, domain=Domain()):
  """The Estimate of a set of trials (protocols.analyze's 'quest' rows).

  Raises:
    ValueError: for no trials.
  """
  difficulties = np.asarray(difficulties, float)
  if difficulties.size == 0:
    raise ValueError("no trials to analyse")
  return estimate(posterior(difficulties, successes, domain))


# --- The procedure. ----------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Trial:
  level_index: int
  trial_index: int


@dataclasses.dataclass(frozen=True)
class Done(Trial):
  success: bool = False


class Quest:
  """One QUEST+ run: ask `next_trial`, run it, `record` its outcome.

  status: 'running', or 'budget_spent' once `budget` trials are recorded.
  """

  def __init__(self, difficulties, budget, domain=Domain()):
    self.difficulties = np.asarray(difficulties, float)
    self.budget = budget
    self._qp = make_questplus(self.difficulties, domain)
    self._visits = {}
    self._upcoming = None  # next_stim is the costly step: asked once per trial
    self.history: List[Done] = []

  @property
  def status(self):
    return "budget_spent" if len(self.history) >= self.budget else "running"

  @property
  def finished(self):
    return self.status != "running"

  def upcoming(self):
    """The trial QUEST+ picks next, whatever the budget."""
    if self._upcoming is None:
      value = self._qp.next_stim["intensity"]
      level = int(np.argmin(np.abs(self.difficulties - value)))
      self._upcoming = Trial(level, self._visits.get(level, 0))
    return self._upcoming

  @property
  def next_trial(self):
    """The Trial to run next, or None when the budget is spent."""
    return None if self.finished else self.upcoming()

  def record(self, success):
    """Records the outcome of the trial `upcoming` names."""
    trial = self.upcoming()
    self._qp.update(stim=dict(intensity=float(self.difficulties[trial.level_index])),
                    outcome=dict(response=OUTCOMES[int(bool(success))]))
    self._visits[trial.level_index] = trial.trial_index + 1
    self.history.append(Done(trial.level_index, trial.trial_index, bool(success)))
    self._upcoming = None

  def estimate(self):
    """The Estimate so far (None before any trial)."""
    return estimate(self._qp) if self.history else None


def restore(procedure, outcomes):
  """The Quest of `procedure` after replaying recorded outcomes.

  outcomes: {(level_index, trial_index): success} of one controller's rows
  of this procedure. Replays while the next trial is recorded (past the
  budget too, if the budget was lowered since).
  Raises:
    ValueError: if some recorded trials are not on QUEST+'s path.
  """
  quest = Quest(procedure.difficulties, procedure.budget, procedure.domain)
  used = set()
  while len(used) < len(outcomes):
    trial = quest.upcoming()
    key = (trial.level_index, trial.trial_index)
    if key not in outcomes:
      break
    quest.record(outcomes[key])
    used.add(key)
  stray = sorted(set(outcomes) - used)
  if stray:
    raise ValueError(f"{procedure.name}: {len(stray)} recorded trial(s) are not on QUEST+'s "
                     f"path (first: level {stray[0][0]}, trial {stray[0][1]}): other rules or "
                     "another domain wrote them; use another --out")
  return quest


def _rows(out):
  path = os.path.join(out, "trials.csv")
  return tables.read_trials(path) if os.path.exists(path) else []


def _mine(rows, procedure, controller):
  return [r for r in rows if r["procedure"] == procedure.name
          and r["levels"] == procedure.num_levels and r["controller"] == controller]


def restore_all(procedure_list, controller_refs, out):
  """[(procedure, controller name, Quest)] from out/trials.csv."""
  rows = _rows(out)
  found = []
  for p in procedure_list:
    for ref in controller_refs:
      outcomes = {(r["level_index"], r["trial_index"]): r["outcome"] == "success"
                  for r in _mine(rows, p, ref.name)}
      found.append((p, ref.name, restore(p, outcomes)))
  return found


# --- Running. ----------------------------------------------------------------------

def run(procedure_list, controller_refs, out, workers=1, backend=sweep.DEFAULT_BACKEND,
        progress=True, argv=None):
  """Runs or resumes one QUEST+ per procedure (QuestProcedure) and controller;
  returns their trial rows, as protocols.sweep.run does. `workers` is unused.

  Raises:
    ImportError: if questplus is not installed (before any file is touched).
    ValueError: for a procedure that is not a QuestProcedure.
  """
  del workers
  import_questplus()
  for p in procedure_list:
    if not isinstance(p, QuestProcedure):
      raise ValueError(f"{p.name} is not a QUEST+ procedure (quest.procedure makes one)")
  return sweep.run_adaptive(procedure_list, controller_refs, out, backend, progress, argv,
                            restore_all)


def _interval(threshold):
  return f"[{threshold.lo:.3f}, {threshold.hi:.3f}]"


def summary(procedure_list, controller_refs, out):
  """One line per QUEST+ run: trials, and its 67 % and 50 % thresholds with
  95 % credible intervals (from the rows: the posterior needs no replay)."""
  rows = _rows(out)
  lines = [f"{'quest':<14} {'controller':<18} {'trials':>6} {'status':<13} "
           f"{'67 % [95% credible]':<26} {'50 % [95% credible]':<26}"]
  for p in procedure_list:
    for ref in controller_refs:
      mine = _mine(rows, p, ref.name)
      status = "budget_spent" if len(mine) >= p.budget else "running"
      cells = ["-", "-"]
      if mine:
        found = analyse([r["difficulty"] for r in mine],
                        [r["outcome"] == "success" for r in mine], p.domain)
        by = {t.criterion: t for t in found.thresholds}
        for i, criterion in enumerate((2.0 / 3.0, 0.5)):
          t = by[criterion]
          value = f"{t.difficulty:.3f}" if t.status == "ok" else t.status
          cells[i] = f"{value} {_interval(t)}"
      lines.append(f"{p.name:<14} {ref.name[:18]:<18} {len(mine):>6} {status:<13} "
                   f"{cells[0]:<26} {cells[1]:<26}")
  return "\n".join(lines)
