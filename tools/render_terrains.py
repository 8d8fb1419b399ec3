"""Renders every terrain at a few difficulties, with Cassie standing in place.

  MUJOCO_GL=osmesa python tools/render_terrains.py            # all, + contact sheet
  MUJOCO_GL=osmesa python tools/render_terrains.py --terrains gap --levels 0.5

Writes one PNG per (terrain, difficulty) to --out (default
results/terrain_renders/, not versioned) and, unless --no-sheet, the contact
sheet docs/terrains.png (rows: terrains; columns: difficulties). With no
GPU, MuJoCo renders through software OSMesa; on Debian install it with
`apt-get install -y libosmesa6`. Exits with status 77 when no OpenGL
context can be made, so tests can skip and say why.
"""
import argparse
import os
import pathlib
import sys

os.environ.setdefault("MUJOCO_GL", "osmesa")

# pylint: disable=g-import-not-at-top,wrong-import-position
import mujoco
import numpy as np
from dm_control import mjcf
from PIL import Image, ImageDraw

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from cassie_suite import arenas

NO_GL = 77
ROOT = pathlib.Path(__file__).resolve().parents[1]

# Free cameras: (look-at point, distance, azimuth deg, elevation deg).
# Azimuth 90 looks along +y: these look from the robot's right, a little
# from behind, so the walking direction runs left to right.
_APPARATUS_VIEW = ((4.3, 0.0, -0.6), 8.0, 72.0, -18.0)
_VIEWS = {
    "flat": ((1.5, 0.0, 0.3), 5.0, 60.0, -20.0),
    "hills": ((4.5, 0.0, 0.0), 11.0, 60.0, -22.0),
    "ridges": ((4.0, 0.0, 0.0), 7.0, 55.0, -25.0),
    "blocks": ((4.0, 0.0, 0.0), 7.0, 55.0, -30.0),
    "stairs": ((4.5, 0.0, 0.3), 7.5, 60.0, -20.0),
}


class NoGL(RuntimeError):
  """No OpenGL context could be made."""


def _cassie():
  try:
    from cassie_suite.walkers import cassie  # The world issue's walker.
  except ImportError:
    return None
  return cassie.Cassie()


def _scene(name, difficulty, seed):
  """Compiled physics with the terrain at `difficulty` and Cassie on the approach."""
  arena = arenas.make(name, seed=seed)
  walker = _cassie()
  if walker is not None:
    arena.add_free_entity(walker)
  physics = mjcf.Physics.from_mjcf_model(arena.mjcf_model)
  arena.regenerate(physics, difficulty, np.random.RandomState(seed))
  if walker is not None:
    walker.after_compile(physics, np.random.RandomState(seed))
    x = arena.geometry.near_edge_x - 1.2 if arena.geometry is not None else 0.5
    walker.set_standing_pose(physics, (x, 0.0), float(arena.height_at(np.array([x, 0.0]))), 0.0)
  physics.forward()
  return physics, walker is not None


def render(name, difficulty, seed=0, width=320, height=200):
  physics, with_cassie = _scene(name, difficulty, seed)
  model = physics.model.ptr
  model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
  model.vis.global_.offheight = max(model.vis.global_.offheight, height)
  lookat, distance, azimuth, elevation = _VIEWS.get(name, _APPARATUS_VIEW)
  camera = mujoco.MjvCamera()
  camera.lookat[:], camera.distance = lookat, distance
  camera.azimuth, camera.elevation = azimuth, elevation
  try:
    renderer = mujoco.Renderer(model, height, width)
  except Exception as e:  # pylint: disable=broad-except
    raise NoGL(f"no OpenGL context with MUJOCO_GL={os.environ['MUJOCO_GL']}: {e}") from e
  with renderer:
    renderer.update_scene(physics.data.ptr, camera=camera)
    return renderer.render(), with_cassie


def contact_sheet(tiles, names, levels, path):
  """Tiles[(name, level)] -> one PNG, rows = terrains, labelled; quantised to stay small."""
  h, w = next(iter(tiles.values())).shape[:2]
  label = 16
  sheet = Image.new("RGB", (w * len(levels), (h + label) * len(names)), "white")
  draw = ImageDraw.Draw(sheet)
  for r, name in enumerate(names):
    for c, level in enumerate(levels):
      y = r * (h + label)
      sheet.paste(Image.fromarray(tiles[(name, level)]), (c * w, y + label))
      draw.text((c * w + 4, y + 2), f"{name}  d = {level:g}", fill="black")
  sheet.quantize(colors=192, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)


def main(argv=None):
  parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  parser.add_argument("--terrains", nargs="*", default=list(arenas.TERRAINS))
  parser.add_argument("--levels", nargs="*", type=float, default=[0.0, 0.5, 1.0])
  parser.add_argument("--out", default=str(ROOT / "results" / "terrain_renders"))
  parser.add_argument("--sheet", default=str(ROOT / "docs" / "terrains.png"))
  parser.add_argument("--no-sheet", action="store_true")
  parser.add_argument("--size", nargs=2, type=int, default=[320, 200], metavar=("W", "H"))
  args = parser.parse_args(argv)

  out = pathlib.Path(args.out)
  out.mkdir(parents=True, exist_ok=True)
  tiles = {}
  for name in args.terrains:
    for level in args.levels:
      try:
        image, with_cassie = render(name, level, width=args.size[0], height=args.size[1])
      except NoGL as e:
        print(e, file=sys.stderr)
        return NO_GL
      tiles[(name, level)] = image
      path = out / f"{name}_d{level:.2f}.png"
      Image.fromarray(image).save(path)
      print(f"{path}{'' if with_cassie else '  (no Cassie walker found)'}")
  if not args.no_sheet:
    pathlib.Path(args.sheet).parent.mkdir(parents=True, exist_ok=True)
    contact_sheet(tiles, args.terrains, args.levels, args.sheet)
    print(f"{args.sheet}: {os.path.getsize(args.sheet) / 1e3:.0f} kB")
  return 0


if __name__ == "__main__":
  sys.exit(main())
