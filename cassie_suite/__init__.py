"""cassie_suite: the world. The Cassie walker, terrain arenas and walking tasks."""
import os

# Scripted training and evaluation never render. Without a display,
# dm_control would probe GLFW at import and warn; rendering scripts set
# MUJOCO_GL themselves (e.g. MUJOCO_GL=osmesa tools/render_terrains.py).
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
  os.environ["MUJOCO_GL"] = "disable"

from cassie_suite.suite import ALL_TASKS, INTERFACE_OPTIONS, load  # pylint: disable=g-import-not-at-top

__all__ = ["ALL_TASKS", "INTERFACE_OPTIONS", "load"]
