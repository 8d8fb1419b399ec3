"""Cassie at reset stands on every terrain without intersecting it."""
import pytest

import cassie_suite as cs
from cassie_suite import arenas


@pytest.mark.parametrize("name", list(arenas.TERRAINS))
def test_cassie_at_reset_intersects_no_terrain(name):
  env = cs.load("blind", terrain=name, difficulty=(0.5, 1.0), seed=3)
  for _ in range(2):
    env.reset()
    physics = env.physics
    walker = set(physics.bind(env.task.walker.mjcf_model.find_all("geom")).element_id)
    contacts = physics.data.contact[:physics.data.ncon]
    for (g1, g2), dist in zip(contacts.geom, contacts.dist):
      if (g1 in walker) != (g2 in walker):  # Robot against terrain.
        assert dist > -1e-3, (name, physics.model.id2name(g1, "geom"),
                              physics.model.id2name(g2, "geom"), dist)
    pelvis = env.task.walker.pelvis_position(physics)
    assert abs(float(env.task.arena.height_at(pelvis[:2]))) < 1e-12  # Started on z = 0.
