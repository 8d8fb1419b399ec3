"""The locomotion clock: cycle time, per-leg swing ratio and period shift.

Phase is kept in cycles, in [0, 1). Each control step advances it by
speed * dt / cycle_time, where `speed` is 1 for the blind controller and is
set by the visual controller's action; the visual controller also adds a
phase offset to the right leg's period shift. So cadence and the left/right
timing can change within an episode without changing the clock's shape.
"""
import dataclasses

import numpy as np

NOMINAL_CYCLE_TIME = 0.7  # s, the public framework's fixed cycle (about 2.86 steps/s).
NOMINAL_SWING_RATIOS = (0.5, 0.5)
NOMINAL_PERIOD_SHIFTS = (0.0, 0.5)  # alternating walk: the legs half a cycle apart.
# Standing as a gait (periodic reward composition, Siekmann et al. 2021): no
# swing at all, so every clock term asks for both feet planted and still.
STANDING_SWING_RATIOS = (0.0, 0.0)


@dataclasses.dataclass
class Clock:
  cycle_time: float = NOMINAL_CYCLE_TIME
  swing_ratios: np.ndarray = dataclasses.field(
      default_factory=lambda: np.array(NOMINAL_SWING_RATIOS))
  period_shifts: np.ndarray = dataclasses.field(
      default_factory=lambda: np.array(NOMINAL_PERIOD_SHIFTS))
  phase: float = 0.0
  # Extra shift (cycles) of the right leg, set by the visual controller.
  phase_offset: float = 0.0

  def reset(self, random_state):
    self.phase = float(random_state.uniform(0.0, 1.0))
    self.phase_offset = 0.0

  def set_standing(self, standing):
    """Switches between the standing gait (no swing) and the nominal walk."""
    self.swing_ratios = np.array(STANDING_SWING_RATIOS if standing else NOMINAL_SWING_RATIOS)

  @property
  def standing(self):
    return not np.any(self.swing_ratios)

  def advance(self, dt, speed=1.0):
    self.phase = (self.phase + speed * dt / self.cycle_time) % 1.0

  def leg_phases(self):
    """Each leg's phase in cycles, with its period shift applied."""
    shifts = self.period_shifts + np.array([0.0, self.phase_offset])
    return (self.phase + shifts) % 1.0

  def observation(self):
    """sin and cos of each leg's phase: [sin L, cos L, sin R, cos R]."""
    angle = 2 * np.pi * self.leg_phases()
    return np.array([np.sin(angle[0]), np.cos(angle[0]), np.sin(angle[1]), np.cos(angle[1])])

  def gait_observation(self):
    """[swing ratio L, swing ratio R, period shift L, period shift R]."""
    shifts = self.period_shifts + np.array([0.0, self.phase_offset])
    return np.concatenate([self.swing_ratios, shifts])

  def swing_weights(self, transition):
    # Called twice per control step: plain floats, no array temporaries.
    """Linear-clock swing weight per leg: 1 in swing, 0 in stance.

    A leg is in stance for the first (1 - r) of its cycle and in swing for the
    last r. The weight ramps 0 -> 1 over the first half of a transition of
    `transition * r` cycles and back to 0 over the last half, both ramps
    inside the swing window.
    """
    shifts = self.period_shifts
    offsets = (0.0, self.phase_offset)
    return [_swing_weight_scalar((self.phase + shifts[i] + offsets[i]) % 1.0,
                                 self.swing_ratios[i], transition) for i in (0, 1)]


def _swing_weight_scalar(x, r, transition):
  start = 1.0 - r
  if x < start:
    return 0.0
  ramp = transition * r / 2
  return min(1.0, (x - start) / ramp, (1.0 - x) / ramp)


def linear_swing_weight(x, swing_ratio, transition):
  """Piecewise-linear swing weight at leg phase `x` (cycles, in [0, 1))."""
  x = np.asarray(x, dtype=float)
  r = np.asarray(swing_ratio, dtype=float)
  ramp = transition * r / 2
  start = 1.0 - r
  up = np.clip((x - start) / ramp, 0.0, 1.0)
  down = np.clip((1.0 - x) / ramp, 0.0, 1.0)
  return np.minimum(up, down) * (x >= start)
