"""Prints the measured geometry of the four apparatus against the study's maps.

  python tools/terrain_geometry_table.py [--long]

Each apparatus is compiled once, regenerated at every difficulty and
measured with MuJoCo ray casts (cassie_suite/arenas/measure.py). The output
is a Markdown table, pasted into docs/design_history.md ("Terrain geometry, measured"): one row per
quantity (--long: one row per figure, with its error). Exits 1 if any figure
misses its map by more than 1 cm or 0.5 deg.
"""
import pathlib
import sys

from dm_control import mjcf

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
# pylint: disable=wrong-import-position
from cassie_suite import arenas
from cassie_suite.arenas import measure

LEVELS = (0.0, 0.25, 0.5, 0.75, 1.0)


def rows():
  """(apparatus, d, quantity, intended, measured) for every measured figure."""
  out = []
  for name in arenas.APPARATUS:
    arena = arenas.make(name)
    physics = mjcf.Physics.from_mjcf_model(arena.mjcf_model)
    for d in LEVELS:
      arena.regenerate(physics, d, None)
      physics.forward()
      if name == "slope":
        m = measure.measure_slope(physics, physics.bind(arena.board).element_id)
        out += [(name, d, "angle (deg)", 90 * d, m["angle_deg"]),
                (name, d, "length along surface (m)", 1.5, m["length"])]
      elif name == "dropoff":
        m = measure.measure_dropoff(physics)
        out.append((name, d, "drop (m)", 1.5 * d, m["drop"]))
      elif name == "gap":
        m = measure.measure_gap(physics)
        out.append((name, d, "width (m)", 1.0 * d, m["width"]))
        if m["depth"] is not None:
          out.append((name, d, "depth (m, >= 1.5)", 2.0, m["depth"]))
      else:
        m = measure.measure_bridge(physics)
        out += [(name, d, "width (m)", 1.02 - 1.0 * d, m["width"]),
                (name, d, "length (m)", 1.5, m["length"]),
                (name, d, "pit depth (m, >= 1.5)", 2.0, m["depth"])]
  return out


def main(argv=None):
  long_form = "--long" in (sys.argv[1:] if argv is None else argv)
  table = rows()
  if long_form:
    print("| apparatus | d | quantity | intended | measured | error |")
    print("|---|---|---|---|---|---|")
    for name, d, quantity, intended, measured in table:
      print(f"| {name} | {d:g} | {quantity} | {intended:.4f} | {measured:.4f} | "
            f"{measured - intended:+.1e} |")
  else:
    # One row per quantity, "intended / measured" per difficulty.
    cells = {}
    for name, d, quantity, intended, measured in table:
      cells.setdefault(f"{name} {quantity}", {})[d] = f"{intended:.3f} / {measured:.4f}"
    print("| intended / measured | " + " | ".join(f"d = {d:g}" for d in LEVELS) + " |")
    print("|---" * (len(LEVELS) + 1) + "|")
    for quantity, by_level in cells.items():
      print(f"| {quantity} | " + " | ".join(by_level.get(d, "-") for d in LEVELS) + " |")
  worst = {}
  for name, _, quantity, intended, measured in table:
    unit = "deg" if "deg" in quantity else "m"
    worst[unit] = max(worst.get(unit, 0.0), abs(measured - intended))
  print("\nlargest error: " + ", ".join(f"{v:.1e} {k}" for k, v in sorted(worst.items())))
  return 0 if worst.get("m", 0) <= 0.01 and worst.get("deg", 0) <= 0.5 else 1


if __name__ == "__main__":
  sys.exit(main())
