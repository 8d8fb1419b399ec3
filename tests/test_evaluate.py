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
  assert sum(s["end_reasons"].values()) == 3
  assert set(s["end_reasons"]) <= {"pelvis_low", "body_contact"}


def test_summary_of_constructed_episodes():
  eps = [dict(command=[0.8, 0, 0], fell=False, forward_speed=0.7, lateral_speed=0.1,
              lateral_drift=0.2, touchdowns_per_cycle=1.0, steps=1000, end_reason="time_limit"),
         dict(command=[0.8, 0, 0], fell=True, forward_speed=0.9, lateral_speed=-0.1,
              lateral_drift=0.4, touchdowns_per_cycle=0.5, steps=500, end_reason="pelvis_low")]
  s = evaluate.summarise(eps)
  assert s["fall_rate"] == 0.5 and s["mean_seconds"] == 15.0
  assert s["end_reasons"] == {"pelvis_low": 1, "time_limit": 1}
  np.testing.assert_allclose([s["forward_speed"], s["forward_speed_error"], s["lateral_speed"],
                              s["max_lateral_drift"], s["touchdowns_per_cycle"]],
                             [0.8, 0.1, 0.0, 0.4, 0.75])


def test_table_lists_every_condition_and_how_episodes_ended():
  ep = dict(command=[0.8, 0, 0], fell=True, forward_speed=0.5, lateral_speed=0.0,
            lateral_drift=0.3, touchdowns_per_cycle=1.0, steps=100, end_reason="pelvis_low")
  s = evaluate.summarise([ep, dict(ep, end_reason="body_contact")])
  table = evaluate.format_table({"test_command": s, "command_bins": {"zero command": s}})
  lines = table.splitlines()
  assert len(lines) == 3 and lines[1].startswith("test 0.8 m/s") and lines[2].startswith("zero command")
  assert "body_contact:1 pelvis_low:1" in lines[1]
