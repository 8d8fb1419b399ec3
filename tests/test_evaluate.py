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
              turn_rate=0.05, lateral_drift=0.2, touchdowns_per_cycle=1.0, steps=1000,
              end_reason="time_limit"),
         dict(command=[0.8, 0.2, -0.3], fell=True, forward_speed=0.9, lateral_speed=-0.1,
              turn_rate=-0.1, lateral_drift=0.4, touchdowns_per_cycle=0.5, steps=500,
              end_reason="pelvis_low")]
  s = evaluate.summarise(eps)
  assert s["fall_rate"] == 0.5 and s["mean_seconds"] == 15.0
  assert s["end_reasons"] == {"pelvis_low": 1, "time_limit": 1}
  np.testing.assert_allclose([s["forward_speed"], s["forward_speed_error"], s["lateral_speed"],
                              s["max_lateral_drift"], s["touchdowns_per_cycle"]],
                             [0.8, 0.1, 0.0, 0.4, 0.75])
  # Tracking errors are per episode, against each episode's own command.
  np.testing.assert_allclose([s["lateral_speed_error"], s["turn_rate"], s["turn_rate_error"]],
                             [(0.1 + 0.3) / 2, -0.025, (0.05 + 0.2) / 2])


def test_table_lists_every_condition_and_how_episodes_ended():
  ep = dict(command=[0.8, 0, 0], fell=True, forward_speed=0.5, lateral_speed=0.0, turn_rate=0.0,
            lateral_drift=0.3, touchdowns_per_cycle=1.0, steps=100, end_reason="pelvis_low")
  s = evaluate.summarise([ep, dict(ep, end_reason="body_contact")])
  table = evaluate.format_table({"test_command": s, "command_bins": {"zero command": s}})
  lines = table.splitlines()
  assert len(lines) == 3 and lines[1].startswith("test 0.8 m/s") and lines[2].startswith("zero command")
  assert "body_contact:1 pelvis_low:1" in lines[1]


def test_turn_rate_is_measured_from_the_pelvis_yaw(monkeypatch):
  # A controller cannot be made to turn on cue, so spin the pelvis itself:
  # every step adds 0.02 s x 0.5 rad/s of yaw to the free joint.
  import cassie_suite
  real_load = cassie_suite.load

  def load(*args, **kwargs):
    env = real_load(*args, **kwargs)
    step = env.step

    def spun_step(action):
      ts = step(action)
      qpos = env.physics.data.qpos
      w, z = qpos[3], qpos[6]
      yaw = 2 * np.arctan2(z, w) + 0.5 * 0.02
      qpos[3:7] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
      env.physics.forward()
      return ts
    env.step = spun_step
    return env
  monkeypatch.setattr(cassie_suite, "load", load)
  episode = evaluate.run_episode(Zero(), evaluate.TEST_COMMAND, 0.2, seed=0)
  assert episode["steps"] == 10
  assert abs(episode["turn_rate"] - 0.5) < 0.05


class GaitRecorder(Zero):
  """Records the gait it is shown; asks for the standing gait like a trained
  controller whose checkpoint recorded stand_gait."""
  task_options = {"stand_gait": True}

  def __init__(self):
    self.gaits = []

  def act(self, timestep):
    self.gaits.append(np.array(timestep.observation["gait"]))
    return np.zeros(10)


def test_episodes_run_with_the_controllers_task_options():
  recorder = GaitRecorder()
  evaluate.run_episode(recorder, (0.0, 0.0, 0.0), 0.2, seed=0)
  np.testing.assert_allclose(recorder.gaits, [[0.0, 0.0, 0.0, 0.5]] * 10)
  plain = GaitRecorder()
  plain.task_options = {}
  evaluate.run_episode(plain, (0.0, 0.0, 0.0), 0.2, seed=0)
  np.testing.assert_allclose(plain.gaits, [[0.5, 0.5, 0.0, 0.5]] * 10)
