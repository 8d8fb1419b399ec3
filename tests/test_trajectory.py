"""Developmental trajectories: members of a run or shipped controller, rows, resuming, plot."""
import csv
import json
import os
import shutil

import pytest

from agents.controllers import composition
from protocols.trials import controllers
from protocols.analysis import trajectory
from test_composition import toy_network

FAKE = "protocols.trials.fake_world:make_scene"
TASK = "visual_single_slopes"


def _rows(path):
  with open(path, newline="") as f:
    return list(csv.DictReader(f))


@pytest.fixture
def shipped(tmp_path):
  """A toy shipped residual: base/, and walker/ with snapshots at 100 and 200
  samples, the one at 200 the final network itself."""
  base = str(tmp_path / "base")
  toy_network(os.path.join(base, "network.npz"))
  composition.write_spec(base, {"name": "base", "root": {"kind": "network",
                                                         "file": "network.npz"}})
  walker = str(tmp_path / "walker")
  toy_network(os.path.join(walker, "snapshots", "100.npz"), seed=1, task=TASK)
  toy_network(os.path.join(walker, "snapshots", "200.npz"), seed=2, task=TASK)
  shutil.copyfile(os.path.join(walker, "snapshots", "200.npz"),
                  os.path.join(walker, "checkpoint.npz"))
  composition.write_spec(walker, {"name": "walker", "root": {
      "kind": "residual", "file": "checkpoint.npz", "base": {"controller": "../base"}}})
  with open(os.path.join(walker, "metadata.json"), "w") as f:
    json.dump({"task": TASK, "samples": 200, "total_samples": 200, "snapshots": [100, 200]}, f)
  return walker


@pytest.fixture
def standing_in(monkeypatch):
  """Toy networks cannot read the stand-in world's (empty) observations:
  every member acts as the scripted zero controller there."""
  monkeypatch.setattr(controllers, "load", lambda ref: controllers.ZeroController())


def test_a_snapshot_file_is_named_by_its_controller_and_checksummed_by_its_bytes(shipped):
  path = os.path.join(shipped, "snapshots", "100.npz")
  (ref,) = controllers.resolve([path])
  assert ref.name == "walker@100" and os.path.abspath(ref.source) == os.path.abspath(path)
  assert controllers.checksum(path) == composition.checksum(path)  # the file's bytes
  assert controllers.checkpoint_name(os.path.join(shipped, "checkpoint.npz")) == (
      "walker@checkpoint")
  with pytest.raises(ValueError, match="checkpoint file .* does not exist"):
    controllers.resolve([os.path.join(shipped, "snapshots", "300.npz")])


def test_a_shipped_residual_has_its_base_its_snapshots_and_itself(shipped):
  members, task = trajectory.members_of(shipped)
  assert task == TASK
  # The snapshot at 200 is the final network: the directory stands for it.
  assert [(m.ref.name, m.samples, m.role) for m in members] == [
      ("base", 0, "base"), ("walker@100", 100, "snapshot"), ("walker", 200, "final")]


def test_the_regimen_chooses_the_obstacles():
  assert trajectory.regimen_procedures("visual_single_slopes") == ("slopes",)
  assert trajectory.regimen_procedures("visual_multi") == (
      "slopes", "dropoffs", "gaps", "bridges")
  assert trajectory.regimen_procedures("visual_combined") == (
      "slopes", "dropoffs", "gaps", "bridges")
  with pytest.raises(ValueError, match="no training regimen"):
    trajectory.regimen_procedures("blind")
  with pytest.raises(ValueError, match="no test apparatus"):
    trajectory.regimen_procedures("visual_standard")


def test_one_row_per_member_and_procedure_and_a_rerun_adds_no_trials(shipped, standing_in):
  out = os.path.join(shipped, "trajectory")
  rows, csv_path, png_path = trajectory.run(shipped, backend=FAKE, progress=False)
  assert csv_path == os.path.join(out, "trajectory.csv") and os.path.getsize(png_path) > 0
  table = _rows(csv_path)
  assert tuple(table[0]) == trajectory.COLUMNS and len(table) == len(rows) == 3
  assert [(r["controller"], r["samples"], r["procedure"]) for r in table] == [
      ("base", "0", "slopes_staircase"), ("walker@100", "100", "slopes_staircase"),
      ("walker", "200", "slopes_staircase")]
  trials = _rows(os.path.join(out, "trials.csv"))
  for r in table:
    # The stand-in falls beyond 50 deg: 0.54 passes, 0.56 is the failing increment.
    assert r["status"] == "met" and float(r["difficulty"]) == pytest.approx(0.54)
    assert float(r["difficulty_lo"]) == pytest.approx(0.54)
    assert float(r["difficulty_hi"]) == pytest.approx(0.56)
    assert float(r["natural_value"]) == pytest.approx(48.6) and r["natural_unit"] == "deg"
    assert float(r["natural_lo"]) < float(r["natural_hi"])
    assert int(r["trials"]) == sum(t["controller"] == r["controller"] for t in trials) <= 40
  manifest = json.load(open(os.path.join(out, "manifest.json")))
  assert set(manifest["controllers"]) == {"base", "walker@100", "walker"}

  before = open(os.path.join(out, "trials.csv")).read()
  again, _, _ = trajectory.run(shipped, backend=FAKE, progress=False)
  assert open(os.path.join(out, "trials.csv")).read() == before
  assert _rows(csv_path) == table and len(again) == 3


def test_a_residual_run_gives_its_base_and_snapshots_on_the_obstacles_asked(
    tmp_path, shipped, standing_in, capsys):
  base = os.path.join(os.path.dirname(shipped), "base")
  blind = {"path": base, "sha256": composition.checksum(base)}  # as agents.train records it
  run_dir = str(tmp_path / "run")
  for samples in (64, 128):
    toy_network(os.path.join(run_dir, "snapshots", f"{samples}.npz"), seed=samples, task=TASK,
                blind=blind)
  toy_network(os.path.join(run_dir, "checkpoint.npz"), seed=3, task=TASK)  # still training
  out = str(tmp_path / "out")
  assert trajectory.main([run_dir, "--procedures", "gaps,bridges", "--budget", "6",
                          "--out", out, "--backend", FAKE, "--quiet"]) == 0
  assert "run@128" in capsys.readouterr().out
  table = _rows(os.path.join(out, "trajectory.csv"))
  assert [(r["controller"], r["samples"], r["procedure"]) for r in table] == [
      ("base", "0", "gaps_staircase"), ("run@64", "64", "gaps_staircase"),
      ("run@128", "128", "gaps_staircase"), ("base", "0", "bridges_staircase"),
      ("run@64", "64", "bridges_staircase"), ("run@128", "128", "bridges_staircase")]
  assert all(int(r["trials"]) <= 6 and r["status"] for r in table)
  assert os.path.exists(os.path.join(out, "trajectory.png"))


def test_bad_input_is_refused_clearly(tmp_path, shipped, capsys):
  shutil.rmtree(os.path.join(shipped, "snapshots"))
  with pytest.raises(ValueError, match="has no snapshots"):
    trajectory.members_of(shipped)
  with pytest.raises(SystemExit) as exit_info:
    trajectory.main([shipped, "--backend", FAKE])
  assert exit_info.value.code == 2 and "has no snapshots" in capsys.readouterr().err
  (tmp_path / "empty").mkdir()
  with pytest.raises(ValueError, match="neither a training run"):
    trajectory.members_of(str(tmp_path / "empty"))
  with pytest.raises(ValueError, match="not a directory"):
    trajectory.members_of(str(tmp_path / "nowhere"))
  with pytest.raises(SystemExit):
    trajectory.main([shipped, "--procedures", "stairs"])


def _plot_row(controller, samples, procedure, difficulty):
  return dict(controller=controller, samples=samples, procedure=procedure, status="met",
              difficulty=difficulty, difficulty_lo=difficulty,
              difficulty_hi=difficulty + 0.02, natural_value=90 * difficulty,
              natural_unit="deg")


def test_the_plot_names_base_and_final_in_full_and_keeps_close_ticks_apart(
    tmp_path, monkeypatch):
  samples = [0, 100, 200, 300, 5000]  # three snapshots close together
  members = ["framework_blind", "run@100", "run@200", "run@300", "a_long_shipped_name"]
  procedures_drawn = ["slopes_staircase", "dropoffs_staircase", "gaps_staircase",
                      "bridges_staircase"]
  rows = [_plot_row(m, s, p, 0.2 + 0.1 * j) for j, p in enumerate(procedures_drawn)
          for m, s in zip(members, samples)]
  kept = []
  monkeypatch.setattr(trajectory.plt, "close", kept.append)
  trajectory.draw(str(tmp_path / "t.png"), rows)
  monkeypatch.undo()
  ax = kept[0].axes[0]
  labels = ax.get_xticklabels()
  assert [t.get_text() for t in labels] == [
      "0\nframework_blind", "100\n", "200\n", "300\n", "5,000\na_long_shipped_name"]
  assert all(t.get_rotation() == 90 for t in labels)
  curves = [line for line in ax.get_lines() if not line.get_label().startswith("_")]
  assert [line.get_label() for line in curves] == ["slopes", "dropoffs", "gaps", "bridges"]
  assert len({line.get_color() for line in curves}) == 4
  trajectory.plt.close("all")
