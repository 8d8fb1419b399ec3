"""Walking figures on scripted controllers with known answers."""
import numpy as np

from agents import evaluate


class Zero:
  """Holds the standing offsets: not a stable stance, so it always falls."""

  def reset(self):
    pass

  def act(self, timestep):
    return np.zeros(10)


def test_zero_controller_always_falls():
  episodes = [evaluate.run_episode(Zero(), evaluate.TEST_COMMAND, 2.0, seed) for seed in range(3)]
  s = evaluate.summarise(episodes)
  assert s["episodes"] == 3 and s["fall_rate"] == 1.0 and s["survival_rate"] == 0.0
  assert all(e["steps"] < 100 for e in episodes)
  assert all(e["end_reason"] in ("pelvis_low", "body_contact") for e in episodes)


def test_summary_of_constructed_episodes():
  eps = [dict(command=[0.8, 0, 0], fell=False, forward_speed=0.7, lateral_speed=0.1,
              lateral_drift=0.2, touchdowns_per_cycle=1.0, steps=1000),
         dict(command=[0.8, 0, 0], fell=True, forward_speed=0.9, lateral_speed=-0.1,
              lateral_drift=0.4, touchdowns_per_cycle=0.5, steps=500)]
  s = evaluate.summarise(eps)
  assert s["fall_rate"] == 0.5 and s["mean_seconds"] == 15.0
  np.testing.assert_allclose([s["forward_speed"], s["forward_speed_error"], s["lateral_speed"],
                              s["max_lateral_drift"], s["touchdowns_per_cycle"]],
                             [0.8, 0.1, 0.0, 0.4, 0.75])
