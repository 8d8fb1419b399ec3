"""The Adolph lab's up-down staircase, as data, and a runner that picks each next trial.

  python -m protocols.run slopes --procedure staircase [--levels 101] [--trials 40] ...

What it encodes (../shared/reference/infant_methods.md, section 2.2, "Staircase /
up-down procedure", and section 2.4, item 1, "Staircase criterion"; that
document marks both as the lab's recalled practice, not a quoted methods
section):
  1. Baseline trials on the easiest setting (Rules.start: difficulty 0, flat).
  2. After a success the next trial is harder, after a failure easier.
  3. Large jumps early, the smallest increment near the limit: steps are
     Rules.large_step until the first failure (that failure's step down
     included), Rules.small_step after it. The infants' smallest increments
     are 2 deg on slopes and about 2 cm elsewhere; 0.02 of difficulty is
     1.8 deg, 3 cm, 2 cm and 2 cm on the study's four maps.
  4. Easy "safe" trials interleaved: every Rules.safe_every-th trial after
     the baseline is at the start level and does not move the staircase.
  5. It goes on until the 67 % criterion holds around the threshold
     (psychometric.rule_threshold, with the small step as the increment):
     the hardest increment with at least Rules.min_trials trials and at
     least 2/3 successes, and the next harder increment with at least
     min_trials trials and under 2/3. It also stops when the threshold is
     off the grid (the hardest level meets the criterion: 'above_range';
     the easiest fails it: 'below_range'), or when the budget (the
     procedure's trials_per_level, since no level can take more trials
     than the whole session) is spent: 'budget_spent'.
What the source leaves open is a field of Rules, with these defaults: 2
baseline trials, steps 0.1 and 0.02, min_trials 3 (2 of 3 is the lab's 67 %),
a safe trial every 5th trial, and the first step taken on the last baseline
trial's outcome.

Identity and resuming: a staircase is a Procedure named NAME + SUFFIX
('slopes_staircase') on a grid of num_levels levels (default GRID_LEVELS,
the study's 101), so its rows, keys and seeds never collide with a sweep's.
A trial's trial_index is how many trials that level had before it, so the
whole sequence is a function of the outcomes so far: `restore` replays
trials.csv through the rules, and the first trial it does not find is the
next one to run. Rows a replay does not reach mean other rules wrote them,
and are refused. Trials run one after another (each waits for the last
outcome), so --workers does not apply.
"""
import dataclasses
import math
import os
from typing import List, Optional

import numpy as np

from protocols.trials import procedures, tables
from protocols.analysis import psychometric
from protocols.trials import sweep

SUFFIX = "_staircase"
GRID_LEVELS = 101
DEFAULT_BUDGET = 40
KINDS = ("baseline", "staircase", "safe")


@dataclasses.dataclass(frozen=True)
class Rules:
  """The staircase's rules (see the module); steps and start in difficulty."""
  start: float = 0.0
  baseline_trials: int = 2
  large_step: float = 0.1
  small_step: float = 0.02
  criterion: float = 2.0 / 3.0
  min_trials: int = 3
  safe_every: int = 5  # 0: no safe trials

  def __post_init__(self):
    if not 0.0 <= self.start <= 1.0:
      raise ValueError("the start difficulty must be in [0, 1]")
    if not 0.0 < self.small_step <= self.large_step:
      raise ValueError("steps must satisfy 0 < small_step <= large_step")
    if not 0.0 < self.criterion < 1.0:
      raise ValueError("the criterion is a success rate in (0, 1)")
    if self.baseline_trials < 0 or self.min_trials < 1 or self.safe_every < 0:
      raise ValueError("baseline_trials and safe_every must be >= 0, min_trials >= 1")
    if self.safe_every == 1:
      raise ValueError("safe_every 1 would make every trial a safe one")

  def level_steps(self, num_levels):
    """(start level, small step, large step) in levels of a num_levels grid.

    Raises:
      ValueError: if the grid cannot hold the steps, or the large step is
        not a whole number of small ones (every level visited must then
        lie on one lattice, start + k small steps).
    """
    if num_levels < 2:
      raise ValueError("a staircase needs at least 2 levels")
    spacing = 1.0 / (num_levels - 1)
    small = max(1, int(math.floor(self.small_step / spacing + 0.5)))
    large = max(1, int(math.floor(self.large_step / spacing + 0.5)))
    if large % small:
      raise ValueError(f"on {num_levels} levels the steps are {large} and {small} levels: "
                       "the large step must be a whole number of small steps")
    return int(math.floor(self.start / spacing + 0.5)), small, large


@dataclasses.dataclass(frozen=True)
class StaircaseProcedure(procedures.Procedure):
  """A procedure whose trials a staircase chooses; trials_per_level is its budget."""
  rules: Rules = Rules()

  def __post_init__(self):
    super().__post_init__()
    self.rules.level_steps(self.num_levels)

  @property
  def budget(self):
    return self.trials_per_level


def procedure(name, levels=None, trials=None, rules=Rules()):
  """The staircase on the study's procedure `name` (procedures.NAMES):
  `levels` grid levels (default GRID_LEVELS), at most `trials` trials
  (default DEFAULT_BUDGET).

  Raises:
    ValueError: for an unknown name, or steps the grid cannot hold.
  """
  return procedures.adaptive(StaircaseProcedure, name, SUFFIX, levels or GRID_LEVELS,
                             trials or DEFAULT_BUDGET, rules=rules)


def is_staircase(procedure_name):
  return procedure_name.endswith(SUFFIX)


# --- The state machine. -----------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Trial:
  level_index: int
  trial_index: int
  kind: str  # one of KINDS


@dataclasses.dataclass(frozen=True)
class Done(Trial):
  success: bool = False


class Staircase:
  """One staircase: ask `next_trial`, run it, `record` its outcome.

  status: 'running', or why it stopped: 'met', 'above_range',
  'below_range', 'budget_spent'. threshold_level: the level index of the
  threshold once 'met', else None.
  """

  def __init__(self, rules, difficulties, budget):
    self.rules = rules
    self.difficulties = np.asarray(difficulties, float)
    self.budget = budget
    self._start, self._small, self._large = rules.level_steps(self.difficulties.size)
    self._bottom = self._start % self._small
    room = self.difficulties.size - 1 - self._start
    self._top = self._start + room // self._small * self._small
    self._level, self._fine = self._start, False
    self._visits = {}
    self.history: List[Done] = []
    self.decision: Optional[psychometric.RuleResult] = None
    self._decided = ""

  @property
  def status(self):
    if self._decided:
      return self._decided
    return "budget_spent" if len(self.history) >= self.budget else "running"

  @property
  def finished(self):
    return self.status != "running"

  @property
  def threshold_level(self):
    if self._decided != "met":
      return None
    return int(np.flatnonzero(np.isclose(self.difficulties, self.decision.difficulty,
                                         rtol=0.0, atol=1e-9))[0])

  def upcoming(self):
    """The next trial by the rules, whatever the budget (None once decided)."""
    if self._decided:
      return None
    t, rules = len(self.history), self.rules
    if t < rules.baseline_trials:
      kind, level = "baseline", self._start
    elif rules.safe_every and (t - rules.baseline_trials + 1) % rules.safe_every == 0:
      kind, level = "safe", self._start
    else:
      kind, level = "staircase", self._level
    return Trial(level, self._visits.get(level, 0), kind)

  @property
  def next_trial(self):
    """The Trial to run next, or None when finished."""
    return None if self.finished else self.upcoming()

  def record(self, success):
    """Records the outcome of the trial `upcoming` names (`next_trial`
    within the budget)."""
    trial = self.upcoming()
    if trial is None:
      raise RuntimeError("the staircase has already decided")
    self._visits[trial.level_index] = trial.trial_index + 1
    self.history.append(Done(trial.level_index, trial.trial_index, trial.kind, bool(success)))
    last_baseline = trial.kind == "baseline" and len(self.history) == self.rules.baseline_trials
    if trial.kind == "staircase" or last_baseline:
      self._step(bool(success))
    self._decide()

  def _step(self, success):
    step = self._small if self._fine else self._large
    if success:
      self._level = min(self._level + step, self._top)
    else:
      self._fine = True
      self._level = max(self._level - step, self._bottom)

  def counts(self):
    """Trials and successes per level tested (psychometric.Counts)."""
    levels = np.array([t.level_index for t in self.history], int)
    return psychometric.Counts.from_trials(self.difficulties[levels],
                                           [t.success for t in self.history])

  def _decide(self):
    counts = self.counts()
    increment = self._small / (self.difficulties.size - 1)
    self.decision = psychometric.rule_threshold(counts, self.rules.criterion,
                                                self.rules.min_trials, increment)
    tested = [t.level_index for t in self.history]
    status = self.decision.status
    if (status == "met" or (status == "above_range" and max(tested) == self._top)
        or (status == "below_range" and min(tested) == self._bottom)):
      self._decided = status


def restore(procedure, outcomes):
  """The staircase of `procedure` after replaying recorded outcomes.

  outcomes: {(level_index, trial_index): success} of one controller's rows
  of this procedure. Replays while the next trial is recorded (past the
  budget too, if the budget was lowered since).
  Raises:
    ValueError: if some recorded trials are not on the staircase's path.
  """
  staircase = Staircase(procedure.rules, procedure.difficulties, procedure.budget)
  used = set()
  while True:
    trial = staircase.upcoming()
    key = None if trial is None else (trial.level_index, trial.trial_index)
    if key not in outcomes:
      break
    staircase.record(outcomes[key])
    used.add(key)
  stray = sorted(set(outcomes) - used)
  if stray:
    raise ValueError(f"{procedure.name}: {len(stray)} recorded trial(s) are not on this "
                     f"staircase's path (first: level {stray[0][0]}, trial {stray[0][1]}): "
                     "other rules wrote them; use another --out")
  return staircase


def _outcomes(rows, procedure, controller):
  return {(r["level_index"], r["trial_index"]): r["outcome"] == "success" for r in rows
          if r["procedure"] == procedure.name and r["levels"] == procedure.num_levels
          and r["controller"] == controller}


def restore_all(procedure_list, controller_refs, out):
  """[(procedure, controller name, Staircase)] from out/trials.csv."""
  path = os.path.join(out, "trials.csv")
  rows = tables.read_trials(path) if os.path.exists(path) else []
  return [(p, ref.name, restore(p, _outcomes(rows, p, ref.name)))
          for p in procedure_list for ref in controller_refs]


# --- Running. ----------------------------------------------------------------------

def run(procedure_list, controller_refs, out, workers=1, backend=sweep.DEFAULT_BACKEND,
        progress=True, argv=None):
  """Runs or resumes one staircase per procedure (StaircaseProcedure) and
  controller; returns their trial rows, as protocols.sweep.run does.

  `workers` is accepted for sweep.run's signature and not used (see module).
  """
  del workers
  for p in procedure_list:
    if not isinstance(p, StaircaseProcedure):
      raise ValueError(f"{p.name} is not a staircase procedure (staircase.procedure makes one)")
  return sweep.run_adaptive(procedure_list, controller_refs, out, backend, progress, argv,
                            restore_all)


def summary(procedure_list, controller_refs, out):
  """One line per staircase: how it ended and where the threshold is."""
  path = os.path.join(out, "trials.csv")
  rows = tables.read_trials(path)
  lines = [f"{'staircase':<18} {'controller':<18} {'trials':>6} {'status':<13} "
           f"{'threshold':>9} {'natural':>9}  criterion"]
  for p, name, staircase in restore_all(procedure_list, controller_refs, out):
    level = staircase.threshold_level
    difficulty = natural = "-"
    if level is not None:
      difficulty = f"{staircase.difficulties[level]:.3f}"
      values = [r["natural_value"] for r in rows if r["procedure"] == p.name
                and r["levels"] == p.num_levels and r["level_index"] == level]
      unit = next((r["natural_unit"] for r in rows if r["procedure"] == p.name), "")
      natural = f"{values[0]:.3g} {unit}" if values else "-"
    note = staircase.decision.note if staircase.decision else ""
    lines.append(f"{p.name:<18} {name[:18]:<18} {len(staircase.history):>6} "
                 f"{staircase.status:<13} {difficulty:>9} {natural:>9}  {note}")
  return "\n".join(lines)
