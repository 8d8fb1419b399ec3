"""tools/render_terrains.py draws terrain pictures (skipped where no OpenGL exists)."""
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

ROOT = pathlib.Path(__file__).resolve().parents[1]
NO_GL = 77


def _backends():
  """GL backends to try: the environment's own (conftest sets 'disable'), then software."""
  chosen = os.environ.get("MUJOCO_GL", "disable")
  return [b for b in (chosen, "osmesa", "egl") if b != "disable"]


@pytest.mark.slow
def test_renders_a_terrain_and_a_contact_sheet(tmp_path):
  failures = []
  for backend in dict.fromkeys(_backends()):
    result = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "render_terrains.py"), "--terrains", "bridge",
         "--levels", "0.5", "--size", "96", "64", "--out", str(tmp_path),
         "--sheet", str(tmp_path / "sheet.png")],
        env=dict(os.environ, MUJOCO_GL=backend), capture_output=True, text=True, timeout=120,
        check=False)
    if result.returncode != NO_GL:
      break
    failures.append(result.stderr.strip())
  else:
    pytest.skip("no OpenGL available for MuJoCo rendering: " + "; ".join(failures))
  assert result.returncode == 0, result.stderr
  image = np.asarray(Image.open(tmp_path / "bridge_d0.50.png"))
  assert image.shape == (64, 96, 3)
  assert image.std() > 10  # A picture, not a blank frame.
  assert (tmp_path / "sheet.png").stat().st_size > 1000


def test_the_readme_contact_sheet_is_small():
  sheet = ROOT / "docs" / "terrains.png"
  if not sheet.exists():
    pytest.skip("docs/terrains.png not rendered yet (tools/render_terrains.py)")
  assert sheet.stat().st_size < 1_000_000
