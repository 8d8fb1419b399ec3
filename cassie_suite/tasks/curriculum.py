"""A per-environment difficulty curriculum for training on an apparatus.

Each environment keeps its own level. After an episode that crossed the
apparatus and did not fall the level rises one step; after a fall it drops
one step (even past the far edge: a crossing that ends on the ground is not
mastered); an
episode that ran out of time without crossing leaves it where it was. Each
episode's difficulty is the level plus a uniform jitter, clipped to the
range. This is the terrain curriculum of massively parallel legged
locomotion (Rudin et al. 2021), per environment rather than per robot
row: samples go where the controller is at the edge of what it can do,
instead of where a fixed draw puts them.

An environment that crosses at the top of the range is sent to a uniform
random level, so the whole range stays in training and nothing learnt at
the easy end is forgotten.

Everything depends only on the environment's own episodes and its random
state, so a seeded environment replays the same sequence of difficulties.
"""
import dataclasses

import numpy as np

from cassie_suite.arenas import base as arena_base

FIELDS = ("start", "step", "jitter", "low", "high")


@dataclasses.dataclass
class DifficultyCurriculum:
  """The curriculum's state and rules (difficulties in [0, 1])."""
  start: float = 0.2
  step: float = 0.05
  jitter: float = 0.05
  low: float = 0.0
  high: float = 1.0

  def __post_init__(self):
    for name in ("start", "low", "high"):
      setattr(self, name, arena_base.check_difficulty(getattr(self, name)))
    for name in ("step", "jitter"):
      value = float(getattr(self, name))
      if not np.isfinite(value) or not 0.0 <= value <= 0.5:
        raise ValueError(f"curriculum {name} must be in [0, 0.5], got {getattr(self, name)!r}")
      setattr(self, name, value)
    if not self.low <= self.start <= self.high:
      raise ValueError(f"curriculum needs low <= start <= high, got {self.low}, {self.start}, "
                       f"{self.high}")
    if self.step == 0.0:
      raise ValueError("curriculum step must be > 0: a zero step is a fixed level")
    self.level = self.start

  @classmethod
  def from_spec(cls, spec):
    """A curriculum from {"start": d, "step": s, "jitter": j, "low": lo,
    "high": hi} (any subset; the rest default), else ValueError."""
    unknown = set(spec) - set(FIELDS)
    if unknown:
      raise ValueError(f"unknown curriculum fields {sorted(unknown)}; known: {list(FIELDS)}")
    try:
      return cls(**{k: float(v) for k, v in spec.items()})
    except (TypeError, ValueError) as error:
      raise ValueError(f"bad difficulty curriculum {spec!r}: {error}") from None

  def record(self, crossed, fell, random_state):
    """Moves the level after one episode's outcome."""
    if fell:
      self.level = max(self.level - self.step, self.low)
    elif crossed:
      if self.level >= self.high - 1e-9:
        self.level = float(random_state.uniform(self.low, self.high))
      else:
        self.level = min(self.level + self.step, self.high)

  def __call__(self, random_state):
    """This episode's difficulty."""
    jitter = random_state.uniform(-self.jitter, self.jitter) if self.jitter else 0.0
    return float(np.clip(self.level + jitter, self.low, self.high))
