"""Pins of the shipped controllers' behaviour (marked `shipped`): a new
shipment updates these on purpose."""
import os

import numpy as np
import pytest

import agents
from agents.controllers import composition

cassie_suite = pytest.importorskip("cassie_suite")
ROOT = os.path.join(os.path.dirname(__file__), os.pardir)
pytestmark = pytest.mark.shipped


def test_the_blind_controller_built_from_its_composition_acts_as_before_it():
  # Actions recorded with the controller loader before controller.json
  # (straight, turning and standing episodes of 3 s).
  recorded = np.load(os.path.join(os.path.dirname(__file__), "data",
                                  "blind_actions_before_composition.npz"))
  controller = agents.load_controller(os.path.join(ROOT, "controllers", "blind"))
  for i in range(3):
    env = cassie_suite.load("blind", command=tuple(recorded[f"command_{i}"]),
                            seed=int(recorded[f"seed_{i}"]), time_limit=3.0,
                            **controller.task_options)
    timestep, actions = env.reset(), []
    controller.reset()
    while not timestep.last():
      actions.append(controller.act(timestep))
      timestep = env.step(actions[-1])
    # Float noise only: the recording's build of XLA is not the tests' (which
    # compile unoptimised, tests/conftest.py); measured apart by 3.7e-7.
    np.testing.assert_allclose(np.array(actions), recorded[f"actions_{i}"], rtol=0, atol=1e-5)


def test_every_shipped_controller_directory_loads_with_its_checksums():
  directory = os.path.join(ROOT, "controllers")
  names = sorted(d for d in os.listdir(directory)
                 if os.path.isfile(os.path.join(directory, d, "controller.json")))
  assert {"blind", "framework_blind"} <= set(names)
  for name in names:
    controller = agents.load_controller(os.path.join(directory, name))
    assert callable(controller.act) and composition.checksum(os.path.join(directory, name))


@pytest.mark.slow
def test_the_framework_blind_controller_walks_at_its_commanded_speeds():
  controller = agents.load_controller(os.path.join(ROOT, "controllers", "framework_blind"))
  for speed in (0.4, 1.2):
    env = cassie_suite.load("blind", command=(speed, 0.0, 0.0), seed=5, time_limit=6.0)
    timestep = env.reset()
    controller.reset()
    start = env.task.walker.pelvis_position(env.physics)[:2].copy()
    heading = env.task.heading
    while not timestep.last():
      timestep = env.step(controller.act(timestep))
    assert env.task.end_reason == "time_limit"
    moved = env.task.walker.pelvis_position(env.physics)[:2] - start
    forward = moved @ np.array([np.cos(heading), np.sin(heading)])
    assert abs(forward / 6.0 - speed) < 0.15, (speed, forward / 6.0)
