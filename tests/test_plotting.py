"""agents.training.plotting.save_figure: the one way figures are written."""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # pylint: disable=wrong-import-position
import numpy as np  # pylint: disable=wrong-import-position
import pytest  # pylint: disable=wrong-import-position
from PIL import Image  # pylint: disable=wrong-import-position

from agents.training import plotting  # pylint: disable=wrong-import-position


def _figure():
  figure, axis = plt.subplots(figsize=(2, 1))
  figure.patch.set_facecolor("white")
  axis.axis("off")
  axis.set_position([0, 0, 1, 1])
  axis.add_patch(matplotlib.patches.Rectangle((0, 0), 0.5, 1, color=(1.0, 0.0, 0.0)))
  axis.add_patch(matplotlib.patches.Rectangle((0.5, 0), 0.5, 1, color=(0.0, 0.0, 1.0)))
  axis.set_xlim(0, 1)
  axis.set_ylim(0, 1)
  return figure


def test_a_png_is_a_palette_image_with_the_figures_colours_and_size(tmp_path):
  figure = _figure()
  path = str(tmp_path / "f.png")
  plotting.save_figure(figure, path, dpi=50)
  with Image.open(path) as image:
    assert image.mode == "P" and image.size == (100, 50)
    assert len(image.getcolors()) <= plotting.PNG_COLOURS
    pixels = np.asarray(image.convert("RGB"))
  np.testing.assert_allclose(pixels[25, 10], [255, 0, 0], atol=8)
  np.testing.assert_allclose(pixels[25, 90], [0, 0, 255], atol=8)
  # The same figure gives the same bytes (redrawing churns nothing).
  again = str(tmp_path / "g.png")
  plotting.save_figure(figure, again, dpi=50)
  assert open(path, "rb").read() == open(again, "rb").read()
  plt.close(figure)


def test_a_palette_png_is_smaller_than_matplotlibs_own(tmp_path):
  figure, axis = plt.subplots(figsize=(6, 4))
  rng = np.random.default_rng(0)
  for i in range(8):
    x = np.linspace(0, 1, 30)
    axis.plot(x, rng.normal(size=30).cumsum(), label=str(i))
    axis.fill_between(x, -1 + i * 0.1, 1 + i * 0.1, alpha=0.15)
  axis.legend()
  plotting.save_figure(figure, str(tmp_path / "palette.png"), dpi=150)
  figure.savefig(str(tmp_path / "rgba.png"), dpi=150)
  assert (tmp_path / "palette.png").stat().st_size < 0.7 * (tmp_path / "rgba.png").stat().st_size
  plt.close(figure)


@pytest.mark.parametrize("extension", ["pdf", "svg"])
def test_other_formats_are_matplotlibs_own(tmp_path, extension):
  figure = _figure()
  path = str(tmp_path / f"f.{extension}")
  plotting.save_figure(figure, path, dpi=50)
  head = open(path, "rb").read(5)
  assert head == (b"%PDF-" if extension == "pdf" else b"<?xml")
  plt.close(figure)
