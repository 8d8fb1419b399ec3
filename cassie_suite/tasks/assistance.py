"""Virtual assistance: a fading hand that holds the pelvis up in training.

A curriculum in the manner of Yu, Turk and Liu (2018, "Learning symmetric
and low-energy locomotion"), and of infants' supported stepping: early in
training a virtual hand carries part of the body weight and resists pelvis
roll and pitch, so the policy can learn to step before it can carry itself
on one leg; the hand fades to zero as the environment accumulates control
steps, and evaluation never has it.

At strength s the hand lifts s * SUPPORT_FRACTION of the body weight and
applies tau = s (KP * tilt - KD * tilting rate) about the world's
horizontal axes only (yaw is left to the policy), set once per control step
in `data.xfrc_applied` of the pelvis. s falls linearly from `strength` to 0
over `fade_steps` control steps of this environment.
"""
import dataclasses

import mujoco
import numpy as np

# Gravity's toppling stiffness of the whole robot about its feet is about
# m g h = 33.3 kg x 9.81 x 0.9 m ~ 290 N m/rad: at s = 1 the hand all but
# cancels it. KD damps the tilting over a 20 ms control step.
KP = 300.0   # N m / rad
KD = 15.0    # N m s / rad (30 already destabilises s = 2: the torque is held 20 ms)
SUPPORT_FRACTION = 0.5
BODY_WEIGHT = 33.3 * 9.81  # N, the model's mass (cassie_figures.json) times g


@dataclasses.dataclass
class Assistance:
  strength: float = 1.0
  fade_steps: int = 100_000
  steps_done: int = 0

  def __post_init__(self):
    if not (np.isfinite(self.strength) and self.strength >= 0):
      raise ValueError(f"assistance strength must be >= 0, got {self.strength!r}")
    if int(self.fade_steps) != self.fade_steps or self.fade_steps < 1:
      raise ValueError(f"assistance fade_steps must be a positive integer, got {self.fade_steps!r}")

  @classmethod
  def from_spec(cls, spec):
    """None (off), a strength, or {"strength": s, "fade_steps": n}."""
    if spec is None or isinstance(spec, cls):
      return spec
    if isinstance(spec, bool):
      raise ValueError(f"assistance must be a strength or a dict, got {spec!r}")
    if isinstance(spec, (int, float)):
      return cls(strength=float(spec))
    if isinstance(spec, dict) and set(spec) <= {"strength", "fade_steps"}:
      return cls(**spec)
    raise ValueError(f"assistance must be a strength or a dict with strength and fade_steps, "
                     f"got {spec!r}")

  @property
  def current_strength(self):
    return self.strength * max(0.0, 1.0 - self.steps_done / self.fade_steps)

  def wrench(self, pelvis_quat, pelvis_angvel_body):
    """World-frame (force, torque), 6 values, on the pelvis for this control step; counts the step."""
    s = self.current_strength
    self.steps_done += 1
    if s == 0.0:
      return np.zeros(6)
    rotation = np.empty(9)
    mujoco.mju_quat2Mat(rotation, np.asarray(pelvis_quat, dtype=float))
    rotation = rotation.reshape(3, 3)
    up = rotation[:, 2]
    tilt = np.cross(up, [0.0, 0.0, 1.0])  # axis * sin(angle) that rights the pelvis
    rate = rotation @ pelvis_angvel_body
    rate[2] = 0.0
    force = np.array([0.0, 0.0, SUPPORT_FRACTION * BODY_WEIGHT])
    return s * np.concatenate([force, KP * tilt - KD * rate])
