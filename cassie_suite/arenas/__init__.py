"""Terrain arenas: the standard training terrains and the infant test apparatus.

  arena = arenas.make("gap", difficulty=0.4)     # compiled with this layout
  arena.regenerate(physics, difficulty, random_state)  # per episode, in place
  arena.height_at(xy); arena.geometry            # ground truth, apparatus edges
"""
from cassie_suite.arenas import base
from cassie_suite.arenas.apparatus import Bridge, Dropoff, Gap, Slope
from cassie_suite.arenas.base import ApparatusGeometry, TerrainArena, check_difficulty
from cassie_suite.arenas.flat import Flat
from cassie_suite.arenas.hills import Hills
from cassie_suite.arenas.standard import Blocks, Ridges, Stairs

STANDARD_TERRAINS = ("flat", "hills", "ridges", "blocks", "stairs")
APPARATUS = ("slope", "dropoff", "gap", "bridge")
TERRAINS = {
    "flat": Flat, "hills": Hills, "ridges": Ridges, "blocks": Blocks, "stairs": Stairs,
    "slope": Slope, "dropoff": Dropoff, "gap": Gap, "bridge": Bridge,
}


def arena_class(name):
  """The arena class registered under `name`; ValueError naming the allowed ones."""
  try:
    return TERRAINS[name]
  except (KeyError, TypeError):
    raise ValueError(
        f"unknown terrain {name!r}; allowed terrains: {', '.join(TERRAINS)}") from None


def make(name, difficulty=0.0, **kwargs):
  """Builds the arena `name` at `difficulty` (checked: a number in [0, 1])."""
  return arena_class(name)(difficulty=check_difficulty(difficulty), **kwargs)
