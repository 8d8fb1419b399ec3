"""The 4 x 4 figure from trials.csv alone."""
import math
import os

import numpy as np
import pytest

from protocols import controllers, figure, procedures, run


def _row(controller, difficulty, outcome, speed=0.5, natural=None):
  return dict(controller=controller, difficulty=difficulty, outcome=outcome,
              speed_on_obstacle=speed, natural_value=natural)


def test_success_curve_and_its_wilson_band():
  rows = ([_row("a", 0.0, "success")] * 4 + [_row("a", 0.5, "success"), _row("a", 0.5, "fall")]
          + [_row("b", 0.0, "fall")])
  got = figure.curves(rows, "success", np.random.default_rng(0))
  d, value, lo, hi = got["a"]
  np.testing.assert_allclose(d, [0.0, 0.5])
  np.testing.assert_allclose(value, [1.0, 0.5])
  assert lo[1] < 0.5 < hi[1] and hi[0] == pytest.approx(1.0)
  assert got["b"][1].tolist() == [0.0]


def test_continuous_curve_is_the_mean_with_a_bootstrap_band():
  rows = [_row("a", 0.2, "fall", s) for s in (0.4, 0.6, math.nan)]
  d, value, lo, hi = figure.curves(rows, "speed_on_obstacle", np.random.default_rng(0))["a"]
  assert value[0] == pytest.approx(0.5) and 0.4 <= lo[0] < 0.5 < hi[0] <= 0.6


def test_draw_writes_png_and_pdf_from_the_csv(tmp_path):
  out = str(tmp_path)
  refs = controllers.resolve(["scripted:zero"])
  run.run([procedures.get("bridges", levels=3, trials=2)], refs, out, 1,
          "protocols.fake_world:make_scene", progress=False)
  paths = figure.draw(out)
  assert [os.path.basename(p) for p in paths] == ["figure.png", "figure.pdf"]
  with open(paths[0], "rb") as f:
    assert f.read(8) == b"\x89PNG\r\n\x1a\n"
  assert os.path.getsize(paths[1]) > 1000
  assert figure.main([out]) == 0


def test_cli_without_results_exits_2(tmp_path):
  with pytest.raises(SystemExit) as exit_info:
    figure.main([str(tmp_path)])
  assert exit_info.value.code == 2


def test_chosen_controllers_are_drawn_alone_under_their_own_name(tmp_path, monkeypatch):
  out = str(tmp_path)
  bridges = procedures.get("bridges", levels=2, trials=1)
  for name in ("one", "two"):
    ref = controllers.ControllerRef(name, "scripted:zero", name * 32)
    run.run([bridges], [ref], out, 1, "protocols.fake_world:make_scene", progress=False)
  labels = []
  original = figure.plt.Axes.plot
  monkeypatch.setattr(figure.plt.Axes, "plot", lambda ax, *a, label=None, **k: (
      labels.append(label), original(ax, *a, label=label, **k))[1])
  paths = figure.draw(out, formats=("png",), controllers=["two"], name="only_two")
  assert paths == [os.path.join(out, "only_two.png")] and os.path.exists(paths[0])
  assert set(labels) == {"two"}
  with pytest.raises(ValueError, match="no trials of three"):
    figure.draw(out, controllers=["two", "three"])
  with pytest.raises(SystemExit) as exit_info:
    figure.main([out, "--controllers", "three"])
  assert exit_info.value.code == 2
  with pytest.raises(SystemExit):
    figure.main([out, "--name", "a/b"])
