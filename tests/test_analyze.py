"""`python -m protocols.analyze` on fake-world and hand-made results directories."""
import csv
import math
import os

import matplotlib.colors
import pytest

from protocols.analysis import analyze
from protocols.trials import controllers, procedures, staircase, tables
from protocols.trials import sweep

FAKE = "protocols.trials.fake_world:make_scene"
ZERO = controllers.resolve(["scripted:zero"])


def _read(path):
  with open(path, newline="") as f:
    return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def fake_results(tmp_path_factory):
  """A sweep and a staircase of the stand-in on slopes (it falls above 50 deg)."""
  out = str(tmp_path_factory.mktemp("results"))
  sweep.run([procedures.get("slopes", levels=11, trials=3)], ZERO, out, 1, FAKE, progress=False)
  staircase.run([staircase.procedure("slopes")], ZERO, out, backend=FAKE, progress=False)
  return out


@pytest.mark.slow
def test_analyze_writes_thresholds_csv_and_the_png(fake_results, tmp_path, capsys):
  out = str(tmp_path / "analysis")
  assert analyze.main([fake_results, "--out", out, "--bootstrap", "50"]) == 0
  assert "slopes_staircase" in capsys.readouterr().out
  rows = _read(os.path.join(out, "thresholds.csv"))
  assert tuple(rows[0]) == analyze.COLUMNS
  # controller x procedure x (fit 50 %, fit 67 %, rule 67 %)
  assert [(r["procedure"], r["method"], float(r["criterion"])) for r in rows] == [
      (p, m, pytest.approx(c)) for p in ("slopes", "slopes_staircase")
      for m, c in (("fit", 0.5), ("fit", 2 / 3), ("rule", 2 / 3))]
  by = {(r["procedure"], r["method"], r["criterion"][:4]): r for r in rows}
  # The sweep: success up to 45 deg (d=0.5), falls from 54 deg (d=0.6): a step.
  fit = by[("slopes", "fit", "0.5")]
  assert fit["status"] == "ok" and 0.5 < float(fit["difficulty"]) < 0.6
  assert (float(fit["difficulty_lo"]), float(fit["difficulty_hi"])) == (0.5, 0.6)
  assert float(fit["natural_value"]) == pytest.approx(90 * float(fit["difficulty"]))
  assert (float(fit["natural_lo"]), float(fit["natural_hi"])) == pytest.approx((45.0, 54.0))
  assert fit["natural_unit"] == "deg" and fit["trials"] == "33" and fit["levels"] == "11"
  assert fit["width"] == "" and "step" in fit["note"]
  rule = by[("slopes", "rule", "0.66")]
  assert (rule["status"], float(rule["difficulty"]), float(rule["natural_value"])) == (
      "met", 0.5, pytest.approx(45.0))
  # The staircase's rule threshold is its own: the hardest 0.02 increment passed.
  assert float(by[("slopes_staircase", "rule", "0.66")]["difficulty"]) == pytest.approx(0.54)
  with open(os.path.join(out, "thresholds.png"), "rb") as f:
    assert f.read(8) == b"\x89PNG\r\n\x1a\n"
  assert not os.path.exists(os.path.join(fake_results, "thresholds.csv"))  # --out honoured


@pytest.mark.slow
def test_analyze_is_deterministic(fake_results, tmp_path):
  texts = []
  for name in ("a", "b"):
    csv_path, _, _ = analyze.analyse_directory(fake_results, str(tmp_path / name), bootstrap=30)
    with open(csv_path) as f:
      texts.append(f.read())
  assert texts[0] == texts[1]


def _write_trials(path, groups):
  """A hand-made trials.csv: groups of (controller, apparatus, {d: (successes, trials)})."""
  rows = []
  for controller, apparatus, table in groups:
    for d, (k, n) in table.items():
      for t in range(n):
        row = {c: "" for c in tables.TRIAL_COLUMNS}
        natural = 1.02 - d if apparatus == "bridge" else 90.0 * d
        row.update(procedure=apparatus + "s", apparatus=apparatus, levels=11,
                   level_index=round(10 * d), difficulty=d, natural_value=natural,
                   natural_unit="m" if apparatus == "bridge" else "deg", controller=controller,
                   trial_index=t, seed=0, footfall_count=0, control_steps=0, stumble_count=0,
                   outcome="success" if t < k else "fall")
        rows.append(row)
  with open(path, "w", newline="") as f:
    writer = csv.DictWriter(f, tables.TRIAL_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)


def test_degenerate_groups_are_recorded_with_flags(tmp_path):
  everything = {d / 10: (4, 4) for d in range(11)}
  weak = {0.0: (3, 4), 0.1: (2, 4), 0.2: (1, 4), 0.3: (0, 4), 0.4: (0, 4), 0.5: (0, 4)}
  _write_trials(str(tmp_path / "trials.csv"), [
      ("strong", "slope", everything),
      ("none", "slope", {d / 10: (0, 4) for d in range(11)}),
      ("two_levels", "slope", {0.0: (4, 4), 0.5: (1, 4)}),
      ("weak", "bridge", weak)])
  _, _, table = analyze.analyse_directory(str(tmp_path), bootstrap=30)
  status = {(r["controller"], r["method"], round(r["criterion"], 2)): r["status"] for r in table}
  assert status[("strong", "fit", 0.5)] == status[("strong", "rule", 0.67)] == "above_range"
  assert status[("none", "fit", 0.67)] == status[("none", "rule", 0.67)] == "below_range"
  assert status[("two_levels", "fit", 0.5)] == "no_fit"
  for r in table:
    if r["status"] not in ("ok", "met"):
      assert math.isnan(r["difficulty"]) and r["note"]
  rows = _read(str(tmp_path / "thresholds.csv"))
  assert all(r["difficulty"] == "" for r in rows if r["status"] not in ("ok", "met"))
  # A bridge narrows as difficulty rises: an open upper difficulty limit is an
  # open lower width limit, and natural_lo <= natural_hi.
  weak_67 = next(r for r in rows if r["controller"] == "weak" and r["method"] == "fit"
                 and r["criterion"].startswith("0.66"))
  assert weak_67["difficulty_lo"] == "-inf" and weak_67["natural_hi"] == "inf"
  assert weak_67["natural_unit"] == "m"


def test_the_natural_scale_follows_the_rows():
  rows = [dict(difficulty=d, natural_value=1.02 - d, natural_unit="m", apparatus="bridge")
          for d in (0.0, 0.5, 1.0)]
  scale = analyze.NaturalScale(rows)
  assert scale(0.25) == pytest.approx(0.77) and scale.per_difficulty == pytest.approx(-1.0)
  assert scale.interval(0.2, math.inf) == (-math.inf, pytest.approx(0.82))
  assert math.isnan(scale(1.5))  # never extrapolated
  assert scale.quantity == "bridge width"


def test_cli_errors_are_clear(tmp_path, capsys):
  with pytest.raises(SystemExit) as exit_info:
    analyze.main([str(tmp_path)])
  assert exit_info.value.code == 2 and "no trials.csv" in capsys.readouterr().err
  with pytest.raises(SystemExit):
    analyze.main([str(tmp_path), "--bootstrap", "0"])


def test_a_note_says_each_sentence_once(tmp_path):
  _write_trials(str(tmp_path / "trials.csv"), [
      ("strong", "slope", {d / 10: (4, 4) for d in range(11)}),
      ("none", "slope", {d / 10: (0, 4) for d in range(11)}),
      ("two_levels", "slope", {0.0: (4, 4), 0.5: (1, 4)})])
  _, _, table = analyze.analyse_directory(str(tmp_path), bootstrap=30)
  for row in table:
    sentences = [s for s in row["note"].split("; ") if s]
    assert len(sentences) == len(set(sentences)), row["note"]


@pytest.mark.slow
def test_the_thresholds_plot_names_every_controller_in_full_in_its_own_colour(
    tmp_path, monkeypatch):
  # Eleven names that agree in their first 14 characters, as the study's do.
  names = [f"visual_single_{i:02d}_controller" for i in range(11)]
  falling = {d / 10: (max(0, 4 - d), 4) for d in range(11)}
  _write_trials(str(tmp_path / "trials.csv"),
                [(n, a, falling) for n in names for a in ("slope", "bridge")])
  kept = []
  monkeypatch.setattr(analyze.plt, "close", kept.append)
  analyze.analyse_directory(str(tmp_path), bootstrap=5)
  monkeypatch.undo()
  (drawn,) = kept
  titled = [ax for ax in drawn.axes if ax.get_title()]
  assert [ax.get_title() for ax in titled] == ["slopes", "bridges"]  # the study's order
  bottom_left = drawn.axes[len(titled)]
  assert [t.get_text() for t in bottom_left.get_yticklabels()] == names
  (legend,) = drawn.legends
  assert [t.get_text() for t in legend.get_texts()] == names
  for ax in titled:
    fitted = [line for line in ax.get_lines() if len(line.get_xdata()) == 200]
    assert len(fitted) == len(names)
    assert len({matplotlib.colors.to_hex(line.get_color()) for line in fitted}) == len(names)
  analyze.plt.close("all")


def _write_outcomes(path, groups):
  """A hand-made trials.csv: groups of (controller, {d: (successes, falls, refusals)})
  on slopes (90 deg per unit of difficulty)."""
  rows = []
  for controller, table in groups:
    for d, counts in table.items():
      outcomes = [o for o, n in zip(("success", "fall", "refused"), counts) for _ in range(n)]
      for t, outcome in enumerate(outcomes):
        row = {c: "" for c in tables.TRIAL_COLUMNS}
        row.update(procedure="slopes", apparatus="slope", levels=11, level_index=round(10 * d),
                   difficulty=d, natural_value=90.0 * d, natural_unit="deg",
                   controller=controller, trial_index=t, seed=0, footfall_count=0,
                   control_steps=0, stumble_count=0, outcome=outcome)
        rows.append(row)
  with open(path, "w", newline="") as f:
    writer = csv.DictWriter(f, tables.TRIAL_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)


def _by(table, controller):
  return {(analyze.response_of(r), r["method"], round(r["criterion"], 2)): r for r in table
          if r["controller"] == controller}


def test_go_no_go_is_fitted_beside_success_where_something_was_refused(tmp_path):
  # Crosses up to d = 0.2, falls from 0.3 to 0.5, refuses from 0.6 on.
  steps = {d / 10: (4, 0, 0) if d <= 2 else (0, 4, 0) if d <= 5 else (0, 0, 4)
           for d in range(11)}
  never = {d / 10: (4, 0, 0) if d <= 4 else (0, 4, 0) for d in range(11)}
  _write_outcomes(str(tmp_path / "trials.csv"), [("steps", steps), ("never", never)])
  _, _, table = analyze.analyse_directory(str(tmp_path), bootstrap=20)
  by = _by(table, "steps")
  assert [(analyze.response_of(r), r["method"]) for r in table if r["controller"] == "steps"] == [
      ("success", "fit"), ("success", "fit"), ("success", "rule"),
      ("go", "fit"), ("go", "fit"), ("go", "rule")]
  success, go = by[("success", "fit", 0.5)], by[("go", "fit", 0.5)]
  # Each a step: its 50 % point between the last level of one and the first of the other.
  assert (success["difficulty_lo"], success["difficulty_hi"]) == (0.2, 0.3)
  assert (go["difficulty_lo"], go["difficulty_hi"]) == (0.5, 0.6)
  assert 0.5 < go["difficulty"] < 0.6 and go["natural_unit"] == "deg"
  assert (go["trials"], go["successes"], success["successes"]) == (44, 24, 12)
  assert (by[("go", "rule", 0.67)]["status"], by[("go", "rule", 0.67)]["difficulty"]) == (
      "met", 0.5)
  assert go["seed"] != success["seed"]  # a bootstrap stream of its own
  # Nothing refused: the success rows alone, as before refusals existed.
  assert {analyze.response_of(r) for r in table if r["controller"] == "never"} == {"success"}
  rows = _read(str(tmp_path / "thresholds.csv"))
  assert tuple(rows[0])[-1] == "response"
  assert [r["response"] for r in rows].count("go") == 3


def test_a_graded_go_function_is_recovered(tmp_path):
  from scipy import stats  # pylint: disable=import-outside-toplevel
  n, table = 200, {}
  for i in range(11):
    d = i / 10
    go = round(n * stats.norm.sf((d - 0.45) / 0.1))
    success = round(n * stats.norm.sf((d - 0.25) / 0.1))
    table[d] = (success, go - success, n - go)
  _write_outcomes(str(tmp_path / "trials.csv"), [("graded", table)])
  _, _, rows = analyze.analyse_directory(str(tmp_path), bootstrap=20)
  by = _by(rows, "graded")
  go, success = by[("go", "fit", 0.5)], by[("success", "fit", 0.5)]
  assert go["difficulty"] == pytest.approx(0.45, abs=0.01)
  assert go["width"] == pytest.approx(0.1, abs=0.01) and go["lapse"] < 0.01
  assert success["difficulty"] == pytest.approx(0.25, abs=0.01)
  assert go["difficulty_lo"] < 0.45 < go["difficulty_hi"]


def test_the_go_rates_are_drawn_where_something_was_refused(tmp_path, monkeypatch):
  steps = {d / 10: (4, 0, 0) if d <= 2 else (0, 4, 0) if d <= 5 else (0, 0, 4)
           for d in range(11)}
  _write_outcomes(str(tmp_path / "trials.csv"), [("steps", steps)])
  kept = []
  monkeypatch.setattr(analyze.plt, "close", kept.append)
  analyze.analyse_directory(str(tmp_path), bootstrap=5)
  monkeypatch.undo()
  top = kept[0].axes[0]
  assert "go rate" in top.get_ylabel()
  assert len([line for line in top.get_lines() if line.get_linestyle() == ":"
              and len(line.get_xdata()) == 200]) == 1  # the go fit, dotted
  analyze.plt.close("all")


def test_a_file_without_the_response_column_is_all_success():
  assert analyze.response_of({"method": "fit"}) == "success"
  assert analyze.response_of({"response": ""}) == "success"
  assert analyze.response_of({"response": "go"}) == "go"


@pytest.mark.shipped
def test_the_shipped_thresholds_fit_go_no_go_exactly_where_a_controller_refused():
  # study/thresholds.csv: success against everything for every controller and
  # obstacle, and go / no-go beside it where that controller refused trials.
  from protocols.storage import pack  # pylint: disable=import-outside-toplevel
  root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
  study = os.path.join(root, "study")
  rows = _read(os.path.join(study, "thresholds.csv"))
  assert tuple(rows[0]) == analyze.COLUMNS
  refused = {(r["controller"], r["procedure"]) for r in _read(pack.trials_table(study))
             if r["outcome"] == "refused"}
  pairs = {(r["controller"], r["procedure"]) for r in rows}
  assert refused and refused <= pairs
  for response, expected in (("success", pairs), ("go", refused)):
    assert {(r["controller"], r["procedure"]) for r in rows
            if analyze.response_of(r) == response} == expected, response
