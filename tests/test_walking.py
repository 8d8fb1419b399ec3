"""The blind walking task through the dm_env interface."""
import dm_env
import numpy as np
import pytest

import cassie_suite
from cassie_suite.tasks import walking


def test_observation_layout():
  env = cassie_suite.load("blind", command=(0.8, 0, 0))
  ts = env.reset()
  assert ts.first()
  assert [(k, v.shape) for k, v in ts.observation.items()] == [
      ("walker/robot_state", (35,)), ("command", (3,)), ("gait", (4,)), ("clock", (4,))]
  np.testing.assert_allclose(ts.observation["command"], [0.8, 0, 0])
  np.testing.assert_allclose(ts.observation["gait"], [0.5, 0.5, 0.0, 0.5])
  assert env.task.observation_layout() == [
      ("walker/robot_state", 35), ("command", 3), ("gait", 4), ("clock", 4)]
  assert env.action_spec().shape == (10,)


def test_fall_ends_with_discount_zero():
  env = cassie_suite.load("blind", seed=0)
  env.reset()
  # Zero PD offsets are not a stable stance: the robot sags and falls in ~1 s.
  for i in range(200):
    ts = env.step(np.zeros(10))
    if ts.last():
      break
  assert ts.last() and ts.discount == 0.0
  assert env.task.end_reason in ("pelvis_low", "body_contact")
  assert 10 < i < 150


def test_time_limit_truncates_with_discount_one():
  env = cassie_suite.load("blind", time_limit=0.1, seed=0)  # 5 control steps
  env.reset()
  steps = [env.step(np.zeros(10)) for _ in range(5)]
  assert [s.step_type for s in steps] == [dm_env.StepType.MID] * 4 + [dm_env.StepType.LAST]
  assert steps[-1].discount == 1.0 and env.task.end_reason == "time_limit"
  assert env.task.time_limit_steps == 5
  assert env.step(np.zeros(10)).first()  # the next step starts a new episode


def test_reward_terms_sum_to_reward_and_are_logged():
  env = cassie_suite.load("blind", seed=0)
  env.reset()
  ts = env.step(np.zeros(10))
  terms = env.task.reward_terms
  assert len(terms) == 14
  assert ts.reward == pytest.approx(sum(terms.values()))
  assert 0.0 < ts.reward <= 1.0


def test_reward_kernels_and_deadbands_reach_the_task_reward():
  kernels = {"x_vel": {"weight": 0.3}, "trq_penalty": {"weight": 0.0}}
  rewards_by_setting = []
  for overrides in ({}, {"reward_kernels": kernels, "deadbands": {"velocity": 0.0}}):
    env = cassie_suite.load("blind", seed=0, command=(0.8, 0.0, 0.0), **overrides)
    env.reset()
    ts = env.step(np.zeros(10))
    rewards_by_setting.append((ts.reward, dict(env.task.reward_terms)))
  (r0, t0), (r1, t1) = rewards_by_setting
  assert r1 == pytest.approx(sum(t1.values()))
  assert t1["trq_penalty"] == 0.0
  # Standing still against 0.8 m/s: the error is far outside any dead band.
  assert t1["x_vel"] == pytest.approx(3.0 * t0["x_vel"])
  assert t1["y_vel"] <= t0["y_vel"]  # a small sideways speed is no longer free
  for name in set(t0) - {"x_vel", "y_vel", "trq_penalty"}:
    assert t1[name] == pytest.approx(t0[name])


def test_velocity_window_averages_the_velocity_the_terms_track():
  # A window of two control steps: each step moves the average halfway to
  # the pelvis velocity, from rest. The errors are then against the
  # command turned to the (random) heading, with no dead band.
  env = cassie_suite.load("blind", seed=0, command=(0.8, 0.0, 0.0), velocity_window=0.04,
                          deadbands={"velocity": 0.0})
  env.reset()
  h = env.task.heading
  target = 0.8 * np.array([np.cos(h), np.sin(h)])
  average = np.zeros(3)
  for _ in range(3):
    env.step(np.zeros(10))
    velocity = env.task.walker.pelvis_linear_velocity(env.physics)
    average += 0.5 * (velocity - average)
    assert env.task.reward_terms["x_vel"] == pytest.approx(0.1 * np.exp(-2 * abs(average[0] - target[0])))
    assert env.task.reward_terms["y_vel"] == pytest.approx(0.1 * np.exp(-2 * abs(average[1] - target[1])))
  assert np.abs(velocity - average).max() > 1e-4  # the average is not the velocity
  with pytest.raises(ValueError, match="velocity_window"):
    cassie_suite.load("blind", velocity_window=0.0)


def test_stand_gait_switches_the_clock_with_the_command():
  # Commands redrawn every 20 steps, half of them stand: both kinds show up.
  ranges = {"forward": [0.8, 0.8], "lateral": [0, 0], "turn": [0, 0],
            "modes": {"stand": 0.5, "walk": 0.5}, "resample_steps": [20, 21]}
  env = cassie_suite.load("blind", seed=3, stand_gait=True, command_ranges=ranges)
  ts = env.reset()
  seen = set()
  hold = np.zeros(10)
  for _ in range(60):
    standing = not np.any(ts.observation["command"])
    seen.add(standing)
    gait = ts.observation["gait"]
    if standing:
      np.testing.assert_allclose(gait, [0.0, 0.0, 0.0, 0.5])
      assert env.task.clock.standing
      # No swing: the planted feet cost nothing in the height terms.
      assert env.task.clock.swing_weights(0.2) == [0.0, 0.0]
    else:
      np.testing.assert_allclose(gait, [0.5, 0.5, 0.0, 0.5])
    ts = env.step(hold)
    if standing and not ts.first():
      terms = env.task.reward_terms
      assert terms["l_foot_cost_pos"] == pytest.approx(0.1)
      assert terms["r_foot_cost_pos"] == pytest.approx(0.1)
    if ts.last():  # zero offsets fall after about 40 steps
      ts = env.reset()
  assert seen == {True, False}
  # Off (the framework), a zero command keeps the walking gait.
  env = cassie_suite.load("blind", seed=3, command=(0.0, 0.0, 0.0))
  np.testing.assert_allclose(env.reset().observation["gait"], [0.5, 0.5, 0.0, 0.5])
  with pytest.raises(ValueError, match="stand_gait"):
    cassie_suite.load("blind", stand_gait="yes")


def test_seed_reproduces_an_episode():
  def episode(seed):
    env = cassie_suite.load("blind", seed=seed)
    rng = np.random.RandomState(5)
    out = [np.concatenate(list(env.reset().observation.values()))]
    for _ in range(30):
      ts = env.step(rng.normal(0, 0.1, 10))
      out.append(np.concatenate(list(ts.observation.values())))
      out.append([ts.reward])
    return np.concatenate(out)
  a, b, c = episode(3), episode(3), episode(4)
  np.testing.assert_array_equal(a, b)
  assert not np.array_equal(a, c)


def test_random_actions_stay_finite_over_200_steps():
  env = cassie_suite.load("blind", seed=2)
  rng = np.random.RandomState(0)
  env.reset()
  for _ in range(200):
    ts = env.step(rng.uniform(-0.5, 0.5, 10))
    for v in ts.observation.values():
      assert np.all(np.isfinite(v))
    assert ts.first() or np.isfinite(ts.reward)


def test_reset_does_not_recompile():
  env = cassie_suite.load("blind", seed=0)
  env.reset()
  model = env.physics.model.ptr
  for _ in range(3):
    env.reset()
  assert env.physics.model.ptr is model


def test_bad_actions_are_refused():
  env = cassie_suite.load("blind")
  env.reset()
  with pytest.raises(ValueError, match="shape"):
    env.step(np.zeros(9))
  with pytest.raises(ValueError, match="finite"):
    env.step(np.full(10, np.nan))


def test_diverging_simulation_ends_the_episode_as_a_failure():
  env = cassie_suite.load("blind", seed=0)
  env.reset()
  env.physics.data.qvel[:] = 1e12  # blow the state up
  ts = env.step(np.zeros(10))
  assert ts.last() and ts.discount == 0.0 and env.task.end_reason == "diverged"


def test_min_reward_ends_the_episode_as_a_fall():
  env = cassie_suite.load("blind", seed=0, min_reward=0.99)  # no real step earns 0.99
  env.reset()
  ts = env.step(np.zeros(10))
  assert ts.last() and ts.discount == 0.0 and env.task.end_reason == "low_reward"


def test_start_heading_random_on_flat_and_facing_the_terrain_elsewhere():
  headings = set()
  for seed in range(3):
    env = cassie_suite.load("blind", seed=seed)
    env.reset()
    headings.add(round(env.task.heading, 6))
  assert len(headings) == 3
  env = cassie_suite.load("blind", terrain="ridges", seed=0)
  env.reset()
  assert env.task.heading == 0.0
  np.testing.assert_allclose(env.task.walker.pelvis_quaternion(env.physics), [1, 0, 0, 0], atol=1e-12)


def test_max_swing_force_ends_a_standing_episode_at_the_first_full_swing():
  env = cassie_suite.load("blind", seed=0, max_swing_force=100.0)
  env.reset()
  clock = env.task.clock
  for step in range(1, 100):
    ts = env.step(np.zeros(10))
    weights = np.asarray(clock.swing_weights(0.2))
    if ts.last():
      break
  # Both feet carry about half the weight (> 100 N) while the robot stands.
  assert env.task.end_reason == "swing_load" and ts.discount == 0.0
  assert np.max(weights) >= 1.0
  # After the 0.5 s grace, within one 0.7 s cycle: each foot swings once.
  assert walking.SWING_LOAD_GRACE_STEPS < step <= walking.SWING_LOAD_GRACE_STEPS + 35
  # Without the option (or with a limit above body weight) it never fires.
  for kwargs in ({}, {"max_swing_force": 1e4}):
    env = cassie_suite.load("blind", seed=0, **kwargs)
    env.reset()
    for _ in range(step + 1):
      if env.step(np.zeros(10)).last():
        break
    assert env.task.end_reason != "swing_load"
  with pytest.raises(ValueError, match="max_swing_force"):
    cassie_suite.load("blind", max_swing_force=-5)


def test_pelvis_yaw_is_the_start_heading():
  env = cassie_suite.load("blind", seed=3)
  for _ in range(3):
    env.reset()
    assert env.task.walker.pelvis_yaw(env.physics) == pytest.approx(env.task.heading, abs=1e-9)


def test_observe_velocity_adds_the_pelvis_velocity_in_the_heading_frame():
  # A turning command: the heading frame moves away from the world's.
  env = cassie_suite.load("blind", seed=4, command=(0.5, 0.0, 0.4), observe_velocity=True)
  ts = env.reset()
  assert list(ts.observation) == ["walker/robot_state", "walker/heading_frame_velocity",
                                  "command", "gait", "clock"]
  assert env.task.observation_layout()[1] == ("walker/heading_frame_velocity", 3)
  walker = env.task.walker
  for _ in range(15):
    ts = env.step(np.zeros(10))
    h = walker.heading_reference
    vx, vy, vz = walker.pelvis_linear_velocity(env.physics)
    np.testing.assert_allclose(ts.observation["walker/heading_frame_velocity"],
                               [np.cos(h) * vx + np.sin(h) * vy, np.cos(h) * vy - np.sin(h) * vx, vz],
                               atol=1e-12)
  assert abs(walker.heading_reference) > 0.1  # the frame did turn
  # Mirrored, the sideways speed flips and nothing else about it changes.
  maps = env.task.mirror_maps()
  assert list(maps.obs_perm[35:38]) == [35, 36, 37]
  assert list(maps.obs_sign[35:38]) == [1, -1, 1]
  assert maps.obs_perm[38] == 38 and maps.obs_sign[39] == -1  # the command follows
  with pytest.raises(ValueError, match="observe_velocity"):
    cassie_suite.load("blind", observe_velocity=1)


def test_upper_body_parts_fall_and_lower_leg_parts_stumble():
  walker = cassie_suite.load("blind").task.walker
  fall = {g.name for g in walker.fall_geoms}
  stumble = {g.name for g in walker.stumble_geoms}
  assert fall == {"cassie-pelvis-geom", "left-hip-pitch-geom", "right-hip-pitch-geom"}
  assert stumble == {f"{s}-{p}" for s in ("left", "right")
                     for p in ("shin-geom", "tarsus", "heel-spring", "plantar-rod")}
  feet = {g.name for g in walker.foot_geoms}
  assert fall | stumble | feet == {g.name for g in walker.collision_geoms}


def test_touching_finds_the_first_part_geom_on_terrain_in_either_slot():
  from cassie_suite.tasks import termination
  part = np.array([False, True, True, False])
  terrain = np.array([True, False, False, False])
  assert termination.touching(np.zeros((0, 2), int), part, terrain) is None
  assert termination.touching(np.array([[1, 2], [3, 0]]), part, terrain) is None
  assert termination.touching(np.array([[3, 0], [0, 2]]), part, terrain) == 2
  assert termination.touching(np.array([[1, 0], [0, 2]]), part, terrain) == 1


def test_lying_on_the_ground_is_a_body_contact_and_sinking_a_little_only_a_stumble():
  env = cassie_suite.load("blind", seed=0)
  env.reset()
  physics, task = env.physics, env.task
  base = task.walker.indices["base_q"]
  standing = physics.data.qpos.copy()
  assert (task.body_contact(physics), task.stumble_contact(physics)) == ("", "")

  def sunk(depth):
    with physics.reset_context():
      physics.data.qpos[:] = standing
      physics.data.qpos[base + 2] = standing[base + 2] - depth
    return task.body_contact(physics), task.stumble_contact(physics)

  # 0.1 m lower the tarsi (lower legs) reach the floor: a stumble, no fall.
  body, stumble = sunk(0.1)
  assert body == "" and stumble.endswith("tarsus")
  # With the pelvis in the floor, the upper body touches it: a fall.
  assert sunk(0.9)[0] == "walker/cassie-pelvis-geom"


def test_crossing_an_apparatus_is_recorded_and_flat_ground_has_none():
  env = cassie_suite.load("visual_single_gaps", terrain="gap", difficulty=0.0, seed=0)
  env.reset()
  task, physics = env.task, env.physics
  assert not task.crossed
  base = task.walker.indices["base_q"]
  far = task.arena.geometry.far_edge_x
  standing = physics.data.qpos.copy()
  for x, crossed in ((far + 0.9, False), (far + 1.05, True), (far + 0.5, True)):
    with physics.reset_context():  # (it resets the state on entry)
      physics.data.qpos[:] = standing
      physics.data.qpos[base] = x
    env.step(np.zeros(12))
    assert task.crossed == crossed, x  # once crossed, it stays so
  flat = cassie_suite.load("blind", seed=0)
  flat.reset()
  flat.step(np.zeros(10))
  assert not flat.task.crossed


def test_approach_draws_the_start_before_the_near_edge():
  approach = {"distance": [0.5, 1.0], "lateral": [-0.2, 0.2]}
  env = cassie_suite.load("visual_single_slopes", terrain="slope", difficulty=0.2, seed=3,
                          approach=approach)
  for _ in range(5):
    env.reset()
    x, y, _ = env.task.walker.pelvis_position(env.physics)
    edge = env.task.arena.geometry.near_edge_x
    assert 0.45 <= edge - x <= 1.05 and abs(y) <= 0.25
  for bad in ({"distance": [1.0, 0.5], "lateral": [0, 0]}, {"distance": [0.1, 1], "lateral": [0, 0]},
              {"distance": [1, 2]}, {"distance": [1, 2], "lateral": [0, 0], "yaw": 1}):
    with pytest.raises(ValueError, match="approach"):
      cassie_suite.load("visual_single_slopes", approach=bad)


def test_up_z_is_the_cosine_of_the_tilt():
  from cassie_suite.tasks import termination
  assert termination.up_z([1.0, 0.0, 0.0, 0.0]) == 1.0
  half = np.sqrt(0.5)
  assert termination.up_z([half, half, 0.0, 0.0]) == pytest.approx(0.0, abs=1e-12)  # 90 deg
  assert termination.up_z([half, 0.0, 0.0, half]) == pytest.approx(1.0)  # a yaw tilts nothing
  assert termination.upright(np.cos(np.radians(29))) and not termination.upright(np.cos(np.radians(31)))
