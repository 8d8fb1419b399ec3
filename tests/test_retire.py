"""Retiring a changed controller's results: archived whole, the directory reusable."""
import csv
import gzip
import json
import os

import pytest

from protocols.trials import controllers, procedures, tables
from protocols.storage import retire
from protocols.trials import sweep

FAKE = "protocols.trials.fake_world:make_scene"
ZERO = controllers.ControllerRef("zero", "scripted:zero", "a" * 64)
OTHER = controllers.ControllerRef("other", "scripted:zero", "b" * 64)
STUDY = [procedures.get("gaps", levels=2, trials=2), procedures.get("bridges", levels=1, trials=2)]


def _rows(path, opener=open):
  with opener(path, "rt", newline="") as f:
    return list(csv.DictReader(f))


def _manifest(out):
  with open(os.path.join(out, "manifest.json")) as f:
    return json.load(f)


def _two_controllers(out):
  sweep.run(STUDY, [ZERO, OTHER], out, workers=1, backend=FAKE, progress=False)
  return _rows(os.path.join(out, "trials.csv")), _rows(os.path.join(out, "footfalls.csv"))


def test_retiring_moves_every_row_to_the_archive_and_frees_the_name(tmp_path):
  out = str(tmp_path)
  trials, footfalls = _two_controllers(out)
  archive, moved, moved_footfalls = retire.retire(out, "zero")
  assert archive == os.path.join(out, "retired", "zero-aaaaaaaaaaaa")
  assert moved == 6 and moved_footfalls == sum(r["controller"] == "zero" for r in footfalls) > 0
  assert _rows(os.path.join(out, "trials.csv")) == [r for r in trials if r["controller"] == "other"]
  assert _rows(os.path.join(out, "footfalls.csv")) == [
      r for r in footfalls if r["controller"] == "other"]
  assert _rows(os.path.join(archive, "trials.csv")) == [
      r for r in trials if r["controller"] == "zero"]
  assert _rows(os.path.join(archive, "footfalls.csv.gz"), gzip.open) == [
      r for r in footfalls if r["controller"] == "zero"]
  manifest = _manifest(out)
  assert set(manifest["controllers"]) == {"other"}
  assert manifest["retired"][0]["sha256"] == "a" * 64
  assert manifest["retired"][0]["trials"] == 6
  assert manifest["retired"][0]["archive"] == os.path.join("retired", "zero-aaaaaaaaaaaa")

  # The reshipped controller (a new checksum) now runs into the same directory.
  reshipped = controllers.ControllerRef("zero", "scripted:zero", "c" * 64)
  with pytest.raises(ValueError, match="changed"):
    sweep.run(STUDY, [controllers.ControllerRef("other", "scripted:zero", "d" * 64)], out,
              workers=1, backend=FAKE, progress=False)
  rows = sweep.run(STUDY, [reshipped], out, workers=1, backend=FAKE, progress=False)
  assert len(rows) == 6
  assert _manifest(out)["controllers"]["zero"]["sha256"] == "c" * 64


def test_a_rerun_after_a_crash_mid_retirement_loses_nothing(tmp_path, monkeypatch):
  out = str(tmp_path)
  trials, footfalls = _two_controllers(out)
  original = tables.AppendOnlyCsv.keep_only

  def crash_on_footfalls(self, keep):
    if self.path.endswith("footfalls.csv"):
      raise KeyboardInterrupt  # the live trials are rewritten, the footfalls not yet
    return original(self, keep)

  monkeypatch.setattr(tables.AppendOnlyCsv, "keep_only", crash_on_footfalls)
  with pytest.raises(KeyboardInterrupt):
    retire.retire(out, "zero")
  assert "zero" in _manifest(out)["controllers"]
  monkeypatch.setattr(tables.AppendOnlyCsv, "keep_only", original)
  archive, _, _ = retire.retire(out, "zero")
  assert _rows(os.path.join(archive, "trials.csv")) == [
      r for r in trials if r["controller"] == "zero"]
  assert _rows(os.path.join(archive, "footfalls.csv.gz"), gzip.open) == [
      r for r in footfalls if r["controller"] == "zero"]
  assert {r["controller"] for r in _rows(os.path.join(out, "footfalls.csv"))} == {"other"}
  assert "zero" not in _manifest(out)["controllers"]


def test_unknown_names_and_directories_are_clear_errors(tmp_path, capsys):
  with pytest.raises(ValueError, match="no manifest"):
    retire.retire(str(tmp_path), "zero")
  _two_controllers(str(tmp_path))
  with pytest.raises(SystemExit) as exit_info:
    retire.main(["nobody", "--out", str(tmp_path)])
  assert exit_info.value.code == 2
  assert "no results of controller 'nobody' (it has: other, zero)" in capsys.readouterr().err


def test_retiring_is_refused_while_a_run_writes_there(tmp_path):
  out = str(tmp_path)
  _two_controllers(out)
  with tables.exclusive(out):
    with pytest.raises(ValueError, match="another run is writing"):
      retire.retire(out, "zero")
  assert "zero" in _manifest(out)["controllers"]
