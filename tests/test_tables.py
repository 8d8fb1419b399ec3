"""Crash-safe append-only tables: torn lines, orphans, headers."""
import pytest

from protocols.trials import tables


def _table(tmp_path):
  table = tables.AppendOnlyCsv(str(tmp_path / "t.csv"), ("a", "b"))
  table.repair()
  return table


def test_new_file_gets_its_header_and_rows_round_trip(tmp_path):
  table = _table(tmp_path)
  table.append([{"a": 1, "b": 0.1}, {"a": "x,y", "b": float("nan")}])
  assert list(table.rows()) == [{"a": "1", "b": "0.1"}, {"a": "x,y", "b": ""}]


def test_a_torn_last_line_is_dropped(tmp_path):
  table = _table(tmp_path)
  table.append([{"a": 1, "b": 2}])
  with open(table.path, "a") as f:
    f.write("3,")  # killed mid-write
  assert table.repair() == 2
  table.append([{"a": 5, "b": 6}])
  assert [r["a"] for r in table.rows()] == ["1", "5"]


def test_a_short_last_line_ending_in_newline_is_dropped(tmp_path):
  table = _table(tmp_path)
  with open(table.path, "a") as f:
    f.write("1,2\n3\n")
  table.repair()
  assert [r["a"] for r in table.rows()] == ["1"]


def test_corruption_before_the_last_line_raises(tmp_path):
  table = _table(tmp_path)
  with open(table.path, "a") as f:
    f.write("3\n1,2\n")
  with pytest.raises(ValueError, match="line 2"):
    table.repair()


def test_a_torn_header_is_rewritten_and_a_foreign_header_refused(tmp_path):
  path = tmp_path / "t.csv"
  path.write_text("a")
  table = tables.AppendOnlyCsv(str(path), ("a", "b"))
  table.repair()
  assert path.read_text() == "a,b\n"
  path.write_text("x,y\n")
  with pytest.raises(ValueError, match="header"):
    table.repair()


def test_keep_only_rewrites_without_the_dropped_rows(tmp_path):
  table = _table(tmp_path)
  table.append([{"a": i, "b": i} for i in range(4)])
  assert table.keep_only(lambda r: int(r["a"]) % 2 == 0) == 2
  assert [r["a"] for r in table.rows()] == ["0", "2"]


def test_results_open_drops_orphan_footfalls_and_refuses_duplicates(tmp_path):
  results = tables.Results(str(tmp_path))
  assert results.open() == set()
  key = dict(procedure="gaps", apparatus="gap", levels=2, level_index=0, controller="c")
  done = dict(key, trial_index=0, **{c: "" for c in tables.TRIAL_COLUMNS if c not in key
                                     and c != "trial_index"})
  results.trials.append([done])
  footfall = {c: "" for c in tables.FOOTFALL_COLUMNS}
  footfall.update(key)
  results.footfalls.append([dict(footfall, trial_index=0), dict(footfall, trial_index=1)])
  completed = results.open()
  assert completed == {("gaps", "gap", "2", "0", "c", "0")}
  assert [r["trial_index"] for r in results.footfalls.rows()] == ["0"]
  results.trials.append([done])
  with pytest.raises(ValueError, match="twice"):
    results.open()


def test_a_trial_row_with_stumbles_reads_back_with_its_types(tmp_path):
  import dataclasses  # pylint: disable=import-outside-toplevel
  from protocols.trials import controllers, fake_world, procedures, trial  # pylint: disable=import-outside-toplevel
  procedure = procedures.get("gaps", levels=2, trials=1)
  result = trial.run_trial(fake_world.make_scene(procedure, 0), controllers.ZeroController(),
                           procedure.trial(0, 0), procedure, "zero")
  result = dataclasses.replace(result, stumbles=trial.Stumbles(2, 0.4, "walker/left-shin-geom"))
  table = tables.AppendOnlyCsv(str(tmp_path / "trials.csv"), tables.TRIAL_COLUMNS)
  table.repair()
  table.append([tables.trial_row(result)])
  (row,) = tables.read_trials(table.path)
  assert (row["stumble_count"], row["first_stumble_time"], row["first_stumble_part"]) == (
      2, 0.4, "walker/left-shin-geom")
  assert row["outcome"] == result.ending.outcome and row["end_time"] == result.ending.time


def test_footfall_times_and_lengths_are_written_to_six_decimals(tmp_path):
  from protocols.trials import controllers, fake_world, procedures, trial  # pylint: disable=import-outside-toplevel
  procedure = procedures.get("gaps", levels=2, trials=1)
  result = trial.run_trial(fake_world.make_scene(procedure, 0), controllers.ZeroController(),
                           procedure.trial(0, 0), procedure, "zero")
  assert result.footfalls
  measured = ("touchdown_time", "liftoff_time", "x", "y", "z", "toe_x", "toe_to_near_edge")
  results = tables.Results(str(tmp_path))
  results.open()
  results.record(result)
  written = list(results.footfalls.rows())
  full = tables.footfall_rows(result, decimals=None)
  assert len(written) == len(full) == len(result.footfalls)
  assert any(repr(f["x"]) != w["x"] for f, w in zip(full, written))  # rounding did something
  for cells, exact in zip(written, full):
    for column in measured:
      text = tables._text(round(exact[column], tables.MEASURED_DECIMALS))  # pylint: disable=protected-access
      assert cells[column] == text
      if text:  # '' is NaN
        assert abs(float(cells[column]) - exact[column]) <= 5e-7
    # Keys and labels are as they were.
    for column in ("difficulty", "foot", "label", "steps_from_edge", "footfall_index"):
      assert cells[column] == tables._text(exact[column])  # pylint: disable=protected-access


def test_a_trials_measurements_are_written_to_six_decimals_and_its_own_values_in_full():
  from protocols.trials import controllers, fake_world, procedures, trial  # pylint: disable=import-outside-toplevel
  procedure = procedures.get("gaps", levels=2, trials=1)
  result = trial.run_trial(fake_world.make_scene(procedure, 0), controllers.ZeroController(),
                           procedure.trial(1, 0), procedure, "zero")
  row, full = tables.trial_row(result), tables.trial_row(result, decimals=None)
  assert any(row[c] != full[c] for c in tables.MEASURED_TRIAL_COLUMNS
             if isinstance(full[c], float) and full[c] == full[c])  # rounding did something
  for column in tables.TRIAL_COLUMNS:
    if column in tables.MEASURED_TRIAL_COLUMNS and isinstance(full[column], float):
      assert tables._text(row[column]) == tables._text(round(full[column], 6))  # pylint: disable=protected-access
    else:
      assert row[column] == full[column], column  # the trial's spec, outcome and counts
  assert full["start_distance"] == result.spec.start_distance
