"""Flat ground: an infinite plane at z = 0."""
import numpy as np

from cassie_suite.arenas import base


class Flat(base.TerrainArena):
  """A plane at z = 0; difficulty has no effect."""

  terrain_name = "flat"
  laid_out_along_x = False

  def _build_terrain(self):
    self.mjcf_model.asset.add(
        "texture", name="grid", type="2d", builtin="checker", width=256, height=256,
        rgb1=[0.35, 0.4, 0.45], rgb2=[0.3, 0.35, 0.4], mark="edge", markrgb=[0.5, 0.5, 0.5])
    self.mjcf_model.asset.add("material", name="grid", texture="grid", texrepeat=[1, 1],
                              texuniform=True, reflectance=0.1)
    self.ground = self.mjcf_model.worldbody.add(
        "geom", name="ground", type="plane", size=[50, 50, 0.25], material="grid",
        group=base.TERRAIN_GEOM_GROUP)

  def height_at(self, xy):
    xy = np.asarray(xy, dtype=float)
    return np.zeros(xy.shape[:-1])
