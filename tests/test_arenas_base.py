"""The arena contract: difficulty checks and the apparatus geometry record."""
import dataclasses

import pytest

from cassie_suite.arenas import base


def test_check_difficulty_accepts_the_unit_interval():
  assert base.check_difficulty(0) == 0.0
  assert base.check_difficulty(1) == 1.0
  assert base.check_difficulty("0.25") == 0.25
  for bad in (-1e-9, 1 + 1e-9, float("nan")):
    with pytest.raises(ValueError):
      base.check_difficulty(bad)


def test_apparatus_geometry_is_frozen_and_gives_the_region():
  g = base.ApparatusGeometry(
      terrain="gap", difficulty=0.5, parameter=0.5, near_edge_x=3.5, far_edge_x=4.0,
      landing_height=0.0, approach_height=0.0, approach_start_x=-4.0, end_x=15.0,
      half_width=5.0, pit_floor_z=-2.0)
  assert g.obstacle_region == (3.5, 4.0)
  assert g.bridge_y is None
  with pytest.raises(dataclasses.FrozenInstanceError):
    g.near_edge_x = 0.0
