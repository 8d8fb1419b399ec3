"""`python -m protocols.analyze` on fake-world and hand-made results directories."""
import csv
import math
import os

import pytest

from protocols import analyze, controllers, procedures, run, staircase, tables

FAKE = "protocols.fake_world:make_scene"
ZERO = controllers.resolve(["scripted:zero"])


def _read(path):
  with open(path, newline="") as f:
    return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def fake_results(tmp_path_factory):
  """A sweep and a staircase of the stand-in on slopes (it falls above 50 deg)."""
  out = str(tmp_path_factory.mktemp("results"))
  run.run([procedures.get("slopes", levels=11, trials=3)], ZERO, out, 1, FAKE, progress=False)
  staircase.run([staircase.procedure("slopes")], ZERO, out, backend=FAKE, progress=False)
  return out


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
