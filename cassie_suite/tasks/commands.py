"""Velocity commands: forward, lateral, turn, drawn in modes and redrawn in an episode.

Modes and their probabilities follow the public Cassie framework (stand 0.2,
turn in place 0.2, walk 0.3, sidestep 0.1, walk and turn 0.2); values with
magnitude <= 0.1 are set to zero; commands are redrawn every N control
steps, N ~ randint(50, 250) drawn at reset. Our forward range is -0.5..1.5
m/s (the framework drew up to 2.0; the study's tests run at 0.8).

`CommandRanges.from_dict` builds other ranges and mode probabilities (a
command curriculum), e.g. {"forward": [0.3, 1.2], "modes": {"stand": 0.2,
"walk": 0.8}}; modes left out get probability 0.
"""
import dataclasses

import numpy as np

MODES = ("stand", "turn_in_place", "walk", "sidestep", "walk_and_turn")
MODE_PROBABILITIES = (0.2, 0.2, 0.3, 0.1, 0.2)
_KEEP = {  # which of (vx, vy, turn) each mode keeps
    "stand": (0, 0, 0), "turn_in_place": (0, 0, 1), "walk": (1, 1, 0),
    "sidestep": (0, 1, 0), "walk_and_turn": (1, 1, 1)}


@dataclasses.dataclass(frozen=True)
class CommandRanges:
  forward: tuple = (-0.5, 1.5)   # m/s
  lateral: tuple = (-0.3, 0.3)   # m/s
  turn: tuple = (-0.4, 0.4)      # rad/s
  deadband: float = 0.1
  resample_steps: tuple = (50, 250)  # redraw period N ~ randint(low, high)
  mode_probabilities: tuple = MODE_PROBABILITIES  # one per entry of MODES

  def __post_init__(self):
    for name in ("forward", "lateral", "turn"):
      low, high = _pair(getattr(self, name), name)
      object.__setattr__(self, name, (low, high))
    low, high = _pair(self.resample_steps, "resample_steps")
    if low != int(low) or high != int(high) or not 1 <= low < high:
      raise ValueError(f"resample_steps must be integers 1 <= low < high, got {self.resample_steps!r}")
    object.__setattr__(self, "resample_steps", (int(low), int(high)))
    if not (np.isfinite(self.deadband) and self.deadband >= 0):
      raise ValueError(f"deadband must be >= 0, got {self.deadband!r}")
    p = np.asarray(self.mode_probabilities, dtype=float)
    if p.shape != (len(MODES),) or np.any(p < 0) or not np.isclose(p.sum(), 1.0):
      raise ValueError(f"mode_probabilities must be {len(MODES)} non-negative numbers "
                       f"(for {MODES}) summing to 1, got {self.mode_probabilities!r}")
    object.__setattr__(self, "mode_probabilities", tuple(float(v) for v in p))

  @classmethod
  def from_dict(cls, spec):
    """Ranges from {"forward": [lo, hi], ..., "modes": {mode: probability}}."""
    if isinstance(spec, cls):
      return spec
    if not isinstance(spec, dict):
      raise ValueError(f"command ranges must be a dict, got {spec!r}")
    spec = dict(spec)
    allowed = ("forward", "lateral", "turn", "deadband", "resample_steps", "modes")
    unknown = sorted(set(spec) - set(allowed))
    if unknown:
      raise ValueError(f"unknown command range key(s) {unknown}; allowed: {list(allowed)}")
    modes = spec.pop("modes", None)
    if modes is not None:
      if not isinstance(modes, dict) or set(modes) - set(MODES):
        raise ValueError(f"modes must map some of {MODES} to probabilities, got {modes!r}")
      spec["mode_probabilities"] = tuple(float(modes.get(m, 0.0)) for m in MODES)
    return cls(**spec)

  def to_dict(self):
    return {"forward": list(self.forward), "lateral": list(self.lateral), "turn": list(self.turn),
            "deadband": self.deadband, "resample_steps": list(self.resample_steps),
            "modes": dict(zip(MODES, self.mode_probabilities))}


def _pair(value, name):
  try:
    low, high = (float(v) for v in value)
  except (TypeError, ValueError):
    raise ValueError(f"{name} must be a (low, high) pair, got {value!r}") from None
  if not (np.isfinite(low) and np.isfinite(high) and low <= high):
    raise ValueError(f"{name} must be finite with low <= high, got {value!r}")
  return low, high


class CommandSampler:
  """Draws (vx, vy, turn) commands; a fixed command is never redrawn."""

  def __init__(self, ranges=CommandRanges(), fixed=None):
    self.ranges = ranges
    self.fixed = None if fixed is None else _check_command(fixed)
    self.command = np.zeros(3)
    self.mode = None
    self._period = 0

  def reset(self, random_state):
    self._period = int(random_state.randint(*self.ranges.resample_steps))
    self._draw(random_state)

  def step(self, step_count, random_state):
    """Redraws the command when `step_count` is a multiple of the period."""
    if self.fixed is None and step_count % self._period == 0:
      self._draw(random_state)

  def _draw(self, random_state):
    if self.fixed is not None:
      self.command, self.mode = self.fixed.copy(), "fixed"
      return
    r = self.ranges
    raw = np.array([random_state.uniform(*r.forward), random_state.uniform(*r.lateral),
                    random_state.uniform(*r.turn)])
    self.mode = MODES[random_state.choice(len(MODES), p=r.mode_probabilities)]
    command = raw * np.array(_KEEP[self.mode])
    command[np.abs(command) <= r.deadband] = 0.0
    self.command = command


def _check_command(command):
  c = np.asarray(command, dtype=float)
  if c.shape != (3,) or not np.all(np.isfinite(c)):
    raise ValueError(f"command must be three finite numbers (vx, vy, turn), got {command!r}")
  return c
