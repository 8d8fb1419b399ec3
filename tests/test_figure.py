"""The 4 x 4 figure from trials.csv alone."""
import math
import os

import matplotlib.colors
import numpy as np
import pytest

from protocols.trials import controllers, procedures
from protocols.analysis import figure
from protocols.trials import sweep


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


@pytest.mark.slow
def test_draw_writes_png_and_pdf_from_the_csv(tmp_path):
  out = str(tmp_path)
  refs = controllers.resolve(["scripted:zero"])
  sweep.run([procedures.get("bridges", levels=3, trials=2)], refs, out, 1,
            "protocols.trials.fake_world:make_scene", progress=False)
  paths = figure.draw(out)
  assert [os.path.basename(p) for p in paths] == ["figure.png", "figure.pdf"]
  with open(paths[0], "rb") as f:
    assert f.read(8) == b"\x89PNG\r\n\x1a\n"
  from PIL import Image  # pylint: disable=import-outside-toplevel
  with Image.open(paths[0]) as image:
    assert image.mode == "P"  # the palette PNG of plotting.save_figure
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
    sweep.run([bridges], [ref], out, 1, "protocols.trials.fake_world:make_scene", progress=False)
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


def _fake_results(out, procedure, names, levels=2):
  """A fake-world run of `names` (each the scripted stand-in) on one procedure."""
  refs = [controllers.ControllerRef(n, "scripted:zero", f"{i:064x}") for i, n in enumerate(names)]
  sweep.run([procedures.get(procedure, levels=levels, trials=1)], refs, out, 1,
            "protocols.trials.fake_world:make_scene", progress=False)


def _drawn(monkeypatch, out, **kwargs):
  """The matplotlib Figure that figure.draw built (kept open to look into)."""
  kept = []
  monkeypatch.setattr(figure.plt, "close", kept.append)
  figure.draw(out, formats=("png",), **kwargs)
  monkeypatch.undo()
  return kept[0]


def _curves(ax):
  """The labelled curves of one panel (axhline and the like are unlabelled)."""
  return [line for line in ax.get_lines() if not line.get_label().startswith("_")]


@pytest.mark.slow
def test_only_the_obstacles_that_were_run_get_columns(tmp_path, monkeypatch):
  out = str(tmp_path)
  _fake_results(out, "slopes", ["a"], levels=3)
  drawn = _drawn(monkeypatch, out)
  titles = [ax.get_title() for ax in drawn.axes if ax.get_title()]
  assert titles == ["Slopes"]
  assert not any(t.get_text() == "no trials" for ax in drawn.axes for t in ax.texts)
  assert figure.columns([]) == list(figure.COLUMNS)  # nothing run: the whole layout
  _fake_results(out, "bridges", ["a"])
  assert [ax.get_title() for ax in _drawn(monkeypatch, out).axes if ax.get_title()] == [
      "Slopes", "Bridges"]
  figure.plt.close("all")


@pytest.mark.slow
def test_every_curve_has_a_colour_of_its_own_and_its_full_name(tmp_path, monkeypatch):
  names = [f"a_rather_long_controller_name_{i:02d}" for i in range(11)]
  out = str(tmp_path)
  _fake_results(out, "bridges", names)
  drawn = _drawn(monkeypatch, out)
  panels = [ax for ax in drawn.axes if _curves(ax)]
  assert len(panels) == len(figure.ROWS)
  for ax in panels:
    colours = [matplotlib.colors.to_hex(line.get_color()) for line in _curves(ax)]
    assert [line.get_label() for line in _curves(ax)] == names
    assert len(set(colours)) == len(names)
    assert not ax.collections  # 11 bands would hide each other: lines alone
  (legend,) = drawn.legends
  assert [t.get_text() for t in legend.get_texts()] == names
  figure.plt.close("all")


def test_bands_are_drawn_for_a_few_curves(tmp_path, monkeypatch):
  out = str(tmp_path)
  _fake_results(out, "bridges", ["one", "two"])
  drawn = _drawn(monkeypatch, out)
  first = drawn.axes[0]
  assert len(_curves(first)) == 2 and len(first.collections) == 2
  # Each band in its curve's colour.
  assert {matplotlib.colors.to_hex(c.get_facecolor()[0], keep_alpha=False)
          for c in first.collections} == {
              matplotlib.colors.to_hex(line.get_color()) for line in _curves(first)}
  figure.plt.close("all")


def test_refusal_rate_curve_and_its_wilson_band():
  rows = [_row("a", 0.5, "refused")] * 3 + [_row("a", 0.5, "fall"), _row("a", 0.0, "success")]
  d, value, lo, hi = figure.curves(rows, "refused", np.random.default_rng(0))["a"]
  np.testing.assert_allclose(d, [0.0, 0.5])
  np.testing.assert_allclose(value, [0.0, 0.75])
  assert lo[1] < 0.75 < hi[1]


@pytest.mark.slow
def test_a_refusal_rate_row_is_drawn_only_where_something_was_refused(tmp_path, monkeypatch):
  assert figure.figure_rows([_row("a", 0.0, "fall")]) == list(figure.ROWS)
  assert [m for m, _ in figure.figure_rows([_row("a", 0.0, "refused")])] == [
      "success", "refused", "speed_on_obstacle", "approach_speed", "last_step_placement"]
  out = str(tmp_path)
  gaps = procedures.get("gaps", levels=3, trials=2)
  # The stand-in walks across (d = 0) and stops before what it would fall into.
  for name, backend in (("walks", "make_scene"), ("cautious", "make_cautious_scene")):
    ref = controllers.ControllerRef(name, "scripted:zero", name * 8)
    sweep.run([gaps], [ref], out, 1, f"protocols.trials.fake_world:{backend}", progress=False)
  drawn = _drawn(monkeypatch, out)
  labels = [ax.get_ylabel() for ax in drawn.axes if ax.get_ylabel()]
  assert labels[:2] == ["success rate", "refusal rate"]
  refusals = {line.get_label(): line.get_ydata().tolist() for line in _curves(drawn.axes[1])}
  assert refusals == {"walks": [0.0, 0.0, 0.0], "cautious": [0.0, 1.0, 1.0]}
  figure.plt.close("all")
