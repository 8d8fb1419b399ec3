"""`python -m protocols.replay RESULTS_DIR`: run recorded trials again, check them, film them.

The entry point; the code is protocols/watching/replay.py.
"""
import ctypes.util
import os
import sys


def _choose_offscreen_gl():
  """MuJoCo reads MUJOCO_GL once, when first imported: choose before that.
  OSMesa renders on the CPU anywhere; EGL is the fallback where it is missing
  (Mesa's EGL renders on the CPU too when there is no GPU)."""
  if "MUJOCO_GL" not in os.environ:
    os.environ["MUJOCO_GL"] = "osmesa" if ctypes.util.find_library("OSMesa") else "egl"


if __name__ == "__main__":
  _choose_offscreen_gl()
  from protocols.watching.replay import main  # pylint: disable=wrong-import-position
  sys.exit(main())
