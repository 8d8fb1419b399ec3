"""The prospective-adjustment table on toy trials with known answers."""

import csv
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from protocols.analysis import adjustment

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def trial(controller, difficulty, success, speed, step):
  return {"controller": controller, "procedure": "gaps", "apparatus": "gap",
          "natural_unit": "m", "difficulty": difficulty, "natural_value": difficulty,
          "outcome": "success" if success else "fall", "approach_speed": speed,
          "step_length_1": step}


def toy_rows():
  rows = []
  for d in (0.0, 0.1):   # band 0: the base crosses all
    rows += [trial("base", d, True, 0.8, 0.30) for _ in range(4)]
    rows += [trial("careful", d, True, 0.8 + 0.01 * i, 0.30) for i in range(4)]
  for d in (0.2, 0.3):   # band 1: the base crosses 3 of 4
    rows += [trial("base", d, i > 0, 0.8, 0.30) for i in range(4)]
    rows += [trial("careful", d, True, 0.7, 0.25) for _ in range(4)]
  for d in (0.4, 0.5):   # band 2: the base crosses 1 of 4: the risky band
    rows += [trial("base", d, i == 0, 0.8, 0.30) for i in range(4)]
    rows += [trial("careful", d, True, 0.5 + 0.01 * i, 0.20) for i in range(4)]
    rows.append(trial("careful", d, False, math.nan, math.nan))  # fell before the edge
  return rows


def test_risky_band_is_the_first_where_the_base_crosses_under_half():
  base = [r for r in toy_rows() if r["controller"] == "base"]
  assert adjustment.risky_band(base) == 2
  assert adjustment.band_of(1.0) == 4 and adjustment.band_of(0.39999) == 1
  assert adjustment.risky_band([trial("base", 0.9, True, 0.8, 0.3)]) is None


def test_changes_are_the_band_means_difference_with_an_interval_around_it():
  table = {r["controller"]: r for r in adjustment.adjustment_table(toy_rows(), "base")}
  careful = table["careful"]
  assert careful["risky_band"] == 2 and careful["base_success_risky"] == 0.25
  # Easy: 0.815 m/s, risky: 0.515 (the fall has no approach and is left out).
  assert careful["speed_change"] == pytest.approx(0.515 - 0.815)
  assert careful["step_change"] == pytest.approx(-0.10)
  assert careful["n_easy"] == 8 and careful["n_risky"] == 8
  assert careful["speed_change_lo"] <= careful["speed_change"] <= careful["speed_change_hi"]
  assert careful["speed_change_hi"] < 0  # the slowing is beyond chance
  # A constant measure has a zero-width interval at exactly its change.
  assert careful["step_change_lo"] == pytest.approx(-0.10)
  assert careful["step_change_hi"] == pytest.approx(-0.10)
  assert table["base"]["speed_change"] == pytest.approx(0.0)


def test_the_same_seed_gives_the_same_interval():
  rng = np.random.RandomState(0)
  rows = toy_rows()
  for row in rows:  # continuous speeds, so that every resample differs
    if row["controller"] == "careful" and not math.isnan(row["approach_speed"]):
      row["approach_speed"] += 0.05 * rng.randn()
  one = adjustment.adjustment_table(rows, "base", seed=3)
  two = adjustment.adjustment_table(rows, "base", seed=3)
  other = adjustment.adjustment_table(rows, "base", seed=4)
  key = lambda t: [(r.get("speed_change_lo"), r.get("speed_change_hi")) for r in t]
  assert key(one) == key(two)
  assert key(one) != key(other)


def test_a_missing_base_is_refused_by_name():
  rows = [r for r in toy_rows() if r["controller"] != "base"]
  with pytest.raises(ValueError, match="base controller 'base'"):
    adjustment.adjustment_table(rows, "base")


def write_trials(directory, rows):
  columns = ["procedure", "apparatus", "natural_unit", "controller", "outcome", "difficulty",
             "natural_value", "approach_speed", "step_length_1"]
  with open(os.path.join(directory, "trials.csv"), "w", newline="") as f:
    writer = csv.DictWriter(f, columns)
    writer.writeheader()
    for row in rows:
      writer.writerow({c: ("" if isinstance(row[c], float) and math.isnan(row[c]) else row[c])
                       for c in columns})


def test_command_writes_the_table_and_refuses_bad_input(tmp_path):
  write_trials(str(tmp_path), toy_rows())
  run = lambda *args: subprocess.run([sys.executable, "-m", "protocols.adjustment", *args],
                                     capture_output=True, text=True, cwd=REPO, check=False)
  done = run(str(tmp_path), "--base", "base")
  assert done.returncode == 0, done.stderr
  with open(tmp_path / "adjustment.csv", newline="") as f:
    rows = {r["controller"]: r for r in csv.DictReader(f)}
  assert float(rows["careful"]["speed_change"]) == pytest.approx(-0.3)
  refused = run(str(tmp_path))  # no framework_blind among these trials
  assert refused.returncode == 2 and "Traceback" not in refused.stderr
  assert "framework_blind" in refused.stderr
  empty = run(str(tmp_path / "nowhere"))
  assert empty.returncode == 2 and "no trials.csv" in empty.stderr
  assert np.isfinite(float(rows["base"]["speed_change_lo"]))


@pytest.mark.shipped
def test_shipped_adjustment_table_is_what_the_study_trials_give():
  """Pins study/adjustment.csv to study/trials.csv (float noise allowed)."""
  from protocols.trials import tables
  study = os.path.join(REPO, "study")
  from protocols.storage import pack
  table = adjustment.adjustment_table(tables.read_trials(pack.trials_table(study)),
                                      "framework_blind")
  with open(os.path.join(study, adjustment.CSV_NAME), newline="") as f:
    shipped = list(csv.DictReader(f))
  assert len(shipped) == len(table) == 52  # 13 controllers x 4 obstacles
  for got, row in zip(table, shipped):
    assert (got["controller"], got["procedure"]) == (row["controller"], row["procedure"])
    for column in ("speed_change", "speed_change_lo", "speed_change_hi", "step_change",
                   "step_change_lo", "step_change_hi"):
      if row[column] == "":  # no trial of a band reached the edge (all refused)
        assert math.isnan(got[column]) and row["note"], row
      else:
        assert got[column] == pytest.approx(float(row[column]), abs=1e-9)
