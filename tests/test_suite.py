import pytest

import cassie_suite


def test_all_tasks_load():
  for name in cassie_suite.ALL_TASKS:
    env = cassie_suite.load(name, seed=0)
    assert env.reset().first()


@pytest.mark.parametrize("name,overrides,match", [
    ("walk", {}, "unknown task 'walk'.*allowed"),
    ("blind", {"speed": 1.0}, "unknown override.*speed.*allowed"),
    ("blind", {"seed": "x"}, "seed must be an int"),
    ("blind", {"time_limit": -1}, "time_limit"),
    ("blind", {"command": (1.0,)}, "three finite"),
    ("blind", {"difficulty": 1.5}, r"difficulty must be a number in \[0, 1\]"),
    ("blind", {"terrain": "lava"}, "unknown terrain 'lava'"),
    ("blind", {"deadbands": {"yaw": 0}}, "unknown deadband key"),
    ("blind", {"reward_kernels": {"x_vel": {"weight": -1}}}, "weight must be a number >= 0"),
])
def test_bad_input_raises_value_error(name, overrides, match):
  with pytest.raises(ValueError, match=match):
    cassie_suite.load(name, **overrides)


def test_start_override_places_the_robot():
  env = cassie_suite.load("blind", terrain="gap", difficulty=0.5,
                          start=lambda random_state, arena: (arena.geometry.near_edge_x - 3.2, 0.1, 0.0))
  env.reset()
  pos = env.task.walker.pelvis_position(env.physics)
  assert abs(pos[0] - 0.3) < 1e-9 and abs(pos[1] - 0.1) < 1e-9
  with pytest.raises(ValueError, match="start must be a callable"):
    cassie_suite.load("blind", start=(0, 0, 0))


def test_command_ranges_override_sets_the_curriculum():
  ranges = {"forward": [0.5, 1.0], "modes": {"walk": 1.0}}
  env = cassie_suite.load("blind", seed=0, command_ranges=ranges)
  try:
    for _ in range(5):
      env.reset()
      vx, vy, turn = env.task.command
      assert 0.5 <= vx <= 1.0 and turn == 0.0
  finally:
    env.close()
  with pytest.raises(ValueError, match="summing to 1"):
    cassie_suite.load("blind", command_ranges={"modes": {"walk": 0.5}})
