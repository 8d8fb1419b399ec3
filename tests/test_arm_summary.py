"""tools/arm_summary.py: a training run's windows, read from toy logs with known sums."""
import csv
import importlib.util
import json
import math
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("arm_summary", ROOT / "tools" / "arm_summary.py")
arm_summary = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(arm_summary)


def _run(directory, iterations=4):
  directory.mkdir()
  with open(directory / "metrics.csv", "w", newline="") as f:
    writer = csv.writer(f)
    writer.writerow(["iteration", "samples"] + list(arm_summary.COLUMNS))
    for i in range(1, iterations + 1):
      writer.writerow([i, 1000 * i, 0.01 * i, 0.1, -1.0, 0.5, 0.2 if i > 1 else "", 100 * i])
  with open(directory / "episodes.jsonl", "w") as f:
    for i in range(1, iterations + 1):
      bins = [[0, 0], [i, i], [2, 1], [0, 0], [0, 0]]  # i episodes at 0.3, 2 at 0.5
      f.write(json.dumps({"iteration": i, "success": {"slope": {"bins": bins}}}) + "\n")
  return directory


def test_windows_sum_the_bins_and_average_the_columns(tmp_path):
  rows, bins = arm_summary.read_run(str(_run(tmp_path / "run")), "slope")
  first, second = arm_summary.window_rows(rows, bins, 2)
  assert first["iterations"] == "1-2" and first["samples"] == 2000
  assert first["bins"][1] == [3, 3] and first["bins"][2] == [4, 2]
  assert first["approx_kl"] == pytest.approx(0.015)
  assert first["grad_cosine"] == pytest.approx(0.2)  # the blank cell is left out
  # Episodes at the bins' centres: (3 x 0.3 + 4 x 0.5) / 7; then (7 x 0.3 + 4 x 0.5) / 11.
  assert first["level"] == pytest.approx(2.9 / 7)
  assert second["level"] == pytest.approx(4.1 / 11)
  table = arm_summary.markdown("run", [first, second])
  assert "| 1-2 | 0.00 M |  | 3/3 = 100% | 2/4 = 50% | 0.414 | 0.0150 |" in table


def test_no_episodes_on_the_terrain_leaves_the_cells_blank(tmp_path):
  rows, bins = arm_summary.read_run(str(_run(tmp_path / "run")), "gap")
  (summary,) = arm_summary.window_rows(rows, bins, 8)
  assert summary["bins"] is None and math.isnan(summary["level"])
  assert math.isnan(arm_summary.mean_level([[0, 0], [0, 0]]))


def test_a_directory_without_logs_is_a_clear_error(tmp_path, capsys):
  with pytest.raises(SystemExit) as exit_info:
    arm_summary.main([str(tmp_path)])
  assert exit_info.value.code == 2
  assert "metrics.csv: not there" in capsys.readouterr().err
