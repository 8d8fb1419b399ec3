"""The study's test procedures, as data.

A Procedure says what the study's infant-style test does on one apparatus:
difficulty levels evenly spread over [0, 1], a number of trials at each,
where the robot starts (U[3, 3.5] m before the near edge, U[0, 0.25] m to
the side of the apparatus's centre line, facing +x), the command (0.8 m/s
straight ahead), the time limit and the outcome criteria. It is a variant
of cassie_suite's walking task on the apparatus arena, not a second world.

Each trial is seeded from (procedure name, apparatus, number of levels,
level index, trial index) through numpy's SeedSequence, so any trial can be
replayed alone, in any process. (The number of levels is part of a level's
identity: level 1 of 11 is d = 0.1, of 101 it is d = 0.01.) Names enter the
seed through SHA-256, never Python's salted hash(). The one seed gives the
environment's random state and the start pose's draws.

A replication (`protocols.run --seed N`) draws fresh trials: with a
replication seed N >= 1, N is the SeedSequence's spawn key, so every trial
gets a seed of its own stream, apart from the study's. The default, 0,
adds nothing: the study's seeds, exactly as before replications existed.
"""
import dataclasses
import hashlib
from typing import Tuple

import numpy as np

from protocols.trials import footfalls, outcomes

NAMES = ("slopes", "dropoffs", "gaps", "bridges")
APPARATUS = {"slopes": "slope", "dropoffs": "dropoff", "gaps": "gap", "bridges": "bridge"}
# (levels, trials per level): the study's own, one whose curves and
# intervals can be read in about two hours per eight controllers here
# (BUILD_NOTES), and a quick look.
SIZES = {"full": (101, 50), "study": (21, 20), "quick": (11, 5)}
DEFAULT_SIZE = "quick"
# Enough for the longest trial: 3.5 m + 1.5 m of obstacle + 1 m at 0.8 m/s is
# 7.5 s; twice that leaves room for a slow, hesitant crossing.
TIME_LIMIT = 15.0


@dataclasses.dataclass(frozen=True)
class TrialSpec:
  """One trial, fully determined: everything needed to replay it."""
  procedure: str
  apparatus: str
  num_levels: int
  level_index: int
  trial_index: int
  difficulty: float
  seed: int
  start_distance: float  # m before the near edge (pelvis x = near - this)
  lateral_offset: float  # m, pelvis y relative to the apparatus centre line
  command: Tuple[float, float, float]
  time_limit: float

  @property
  def key(self):
    """Identity of the trial within one controller's results."""
    return (self.procedure, self.apparatus, self.num_levels, self.level_index, self.trial_index)


@dataclasses.dataclass(frozen=True)
class Procedure:
  """An infant-style test procedure on one apparatus (see the module)."""
  name: str
  apparatus: str
  num_levels: int = SIZES["full"][0]
  trials_per_level: int = SIZES["full"][1]
  start_distance: Tuple[float, float] = (3.0, 3.5)
  lateral_offset: Tuple[float, float] = (0.0, 0.25)
  command: Tuple[float, float, float] = (0.8, 0.0, 0.0)
  time_limit: float = TIME_LIMIT
  criteria: outcomes.Criteria = outcomes.Criteria()
  thresholds: footfalls.Thresholds = footfalls.Thresholds()
  replication_seed: int = 0  # 0: the study's trials; N >= 1: a replication's (module)

  def __post_init__(self):
    if self.num_levels < 1 or self.trials_per_level < 1:
      raise ValueError("a procedure needs at least one level and one trial per level")
    if not isinstance(self.replication_seed, int) or self.replication_seed < 0:
      raise ValueError(f"a replication seed is an integer >= 0, got {self.replication_seed!r}")

  @property
  def difficulties(self):
    """The levels' difficulties, evenly spaced over [0, 1] (0 if one level)."""
    if self.num_levels == 1:
      return np.zeros(1)
    return np.linspace(0.0, 1.0, self.num_levels)

  @property
  def num_trials(self):
    return self.num_levels * self.trials_per_level

  def trial_seed(self, level_index, trial_index):
    """The trial's seed, a uint32 (what np.random.RandomState accepts)."""
    entropy = [stable_word(self.name), stable_word(self.apparatus), self.num_levels,
               level_index, trial_index]
    # No spawn key at 0: the seeds every earlier result was written with.
    spawn_key = (self.replication_seed,) if self.replication_seed else ()
    sequence = np.random.SeedSequence(entropy, spawn_key=spawn_key)
    return int(sequence.generate_state(1, np.uint32)[0])

  def trial(self, level_index, trial_index):
    """The TrialSpec of one trial."""
    if not (0 <= level_index < self.num_levels and 0 <= trial_index < self.trials_per_level):
      raise IndexError(f"no trial ({level_index}, {trial_index}) in {self.name}")
    seed = self.trial_seed(level_index, trial_index)
    rng = np.random.default_rng(seed)
    start = float(rng.uniform(*self.start_distance))
    lateral = float(rng.uniform(*self.lateral_offset))
    return TrialSpec(self.name, self.apparatus, self.num_levels, level_index, trial_index,
                     float(self.difficulties[level_index]), seed, start, lateral,
                     tuple(self.command), self.time_limit)

  def level_trials(self, level_index):
    return [self.trial(level_index, t) for t in range(self.trials_per_level)]

  def resized(self, num_levels=None, trials_per_level=None):
    return dataclasses.replace(
        self, num_levels=num_levels or self.num_levels,
        trials_per_level=trials_per_level or self.trials_per_level)

  def as_dict(self):
    """The procedure as manifest.json records it. The replication seed only
    when it is not 0: a default run's entry stays what it always was, so
    results written before replications existed compare equal."""
    fields = dataclasses.asdict(self)
    if not self.replication_seed:
      del fields["replication_seed"]
    return fields


def stable_word(text, bits=64):
  """A stable integer of `bits` bits (a multiple of 8) from a string, never
  Python's salted hash: the low bits of one SHA-256, so the 32-bit word is
  the 64-bit word's low half."""
  return int.from_bytes(hashlib.sha256(text.encode()).digest()[:bits // 8], "little")


PROCEDURES = {name: Procedure(name, APPARATUS[name]) for name in NAMES}


def get(name, size=DEFAULT_SIZE, levels=None, trials=None):
  """A named procedure at a named size, optionally with levels / trials set.

  Raises:
    ValueError: for an unknown name or size.
  """
  if name not in PROCEDURES:
    raise ValueError(f"unknown procedure {name!r}; choose from {NAMES}")
  if size not in SIZES:
    raise ValueError(f"unknown size {size!r}; choose from {tuple(SIZES)}")
  num_levels, per_level = SIZES[size]
  return PROCEDURES[name].resized(levels or num_levels, trials or per_level)


def adaptive(procedure_class, name, suffix, levels, trials, **design):
  """The study's procedure `name` run by an adaptive design: a
  `procedure_class` (a Procedure subclass with the design's own fields in
  `design`) named `name + suffix`, on `levels` grid levels with a budget of
  `trials` trials.

  Raises:
    ValueError: for an unknown name.
  """
  if name not in PROCEDURES:
    raise ValueError(f"unknown procedure {name!r}; choose from {NAMES}")
  base = PROCEDURES[name]
  fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
  fields.update(name=name + suffix, num_levels=levels, trials_per_level=trials)
  return procedure_class(**fields, **design)
