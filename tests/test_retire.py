"""Retiring a changed controller's results: kept in git history or an archive, the
directory reusable."""
import csv
import gzip
import json
import os
import subprocess

import pytest

from protocols.trials import controllers, procedures, tables
from protocols.storage import pack, retire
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


def _crash_between_the_tables(monkeypatch):
  """Makes the retirement's rewrite of footfalls.csv (the live trials are
  rewritten by then) raise; returns the original method."""
  original = tables.AppendOnlyCsv.keep_only

  def crash_on_footfalls(self, keep):
    if self.path.endswith("footfalls.csv") and any(not keep(r) for r in self.rows()):
      raise KeyboardInterrupt
    return original(self, keep)

  monkeypatch.setattr(tables.AppendOnlyCsv, "keep_only", crash_on_footfalls)
  return original


def test_a_rerun_after_a_crash_mid_retirement_loses_nothing(tmp_path, monkeypatch):
  out = str(tmp_path)
  trials, footfalls = _two_controllers(out)
  original = _crash_between_the_tables(monkeypatch)
  with pytest.raises(KeyboardInterrupt):
    retire.retire(out, "zero")
  assert "zero" in _manifest(out)["controllers"]
  assert {r["controller"] for r in _rows(os.path.join(out, "trials.csv"))} == {"other"}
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


def _git(repo, *arguments):
  subprocess.run(("git", "-c", "user.name=test", "-c", "user.email=test@example.org",
                  "-c", "commit.gpgsign=false") + arguments, cwd=repo, check=True,
                 capture_output=True)


def _committed_results(tmp_path, packed=False):
  """A git repository whose results directory `out` holds two controllers, committed."""
  repo = tmp_path / "repo"
  out = str(repo / "results")
  os.makedirs(out)
  _git(repo, "init", "-q")
  trials, footfalls = _two_controllers(out)
  if packed:
    pack.pack(out)
    with open(repo / ".gitignore", "w") as f:
      f.write("results/footfalls.csv\nresults/trials.csv\n")  # as study/ is committed
  _git(repo, "add", "-A")
  _git(repo, "commit", "-q", "-m", "results")
  head = subprocess.run(("git", "rev-parse", "HEAD"), cwd=repo, capture_output=True,
                        check=True, text=True).stdout.strip()
  return repo, out, trials, footfalls, head


@pytest.mark.parametrize("packed", [False, True])
def test_committed_rows_are_not_copied_and_come_back_from_history(tmp_path, packed):
  repo, out, trials, footfalls, head = _committed_results(tmp_path, packed)
  where, moved, _ = retire.retire(out, "zero")
  assert "git history" in where and moved == 6
  assert not os.path.exists(os.path.join(out, "retired"))
  entry = _manifest(out)["retired"][0]
  assert entry["commit"] == head and "archive" not in entry and "pending" not in entry
  assert entry["rows"] == ({"trials": "results/trials/zero.csv.gz",
                            "footfalls": "results/footfalls/zero.csv.gz"} if packed else
                           {"trials": "results/trials.csv", "footfalls": "results/footfalls.csv"})
  assert {r["controller"] for r in _rows(os.path.join(out, "trials.csv"))} == {"other"}

  to = str(tmp_path / "zero_rows")
  retire.main(["--out", out, "--extract", "zero", "--to", to])
  assert _rows(os.path.join(to, "trials.csv")) == [r for r in trials if r["controller"] == "zero"]
  assert _rows(os.path.join(to, "footfalls.csv.gz"), gzip.open) == [
      r for r in footfalls if r["controller"] == "zero"]
  with pytest.raises(ValueError, match="not empty"):
    retire.extract(out, "zero", to)


def test_rows_not_committed_as_they_are_go_to_an_archive(tmp_path):
  repo, out, trials, _, _ = _committed_results(tmp_path)
  # A third controller's rows, not committed, make trials.csv differ from HEAD.
  sweep.run(STUDY, [controllers.ControllerRef("third", "scripted:zero", "e" * 64)], out,
            workers=1, backend=FAKE, progress=False)
  where, _, _ = retire.retire(out, "zero")
  assert where == os.path.join(out, "retired", "zero-aaaaaaaaaaaa")
  assert _rows(os.path.join(where, "trials.csv")) == [
      r for r in trials if r["controller"] == "zero"]

  # Once the archive is committed, history holds it: --drop-archives removes the copy.
  _git(repo, "add", "-A")
  _git(repo, "commit", "-q", "-m", "retired zero")
  retire.main(["--out", out, "--drop-archives"])
  assert not os.path.exists(os.path.join(out, "retired"))
  entry = retire.find(out, "zero-aaaaaaaaaaaa")
  assert entry["rows"]["trials"] == "results/retired/zero-aaaaaaaaaaaa/trials.csv"
  back, _ = retire.retired_rows(out, entry)
  assert back == [r for r in trials if r["controller"] == "zero"]


def test_a_crash_mid_retirement_from_history_is_finished_by_the_rerun(tmp_path, monkeypatch):
  _, out, trials, _, head = _committed_results(tmp_path)
  original = _crash_between_the_tables(monkeypatch)
  with pytest.raises(KeyboardInterrupt):
    retire.retire(out, "zero")
  assert _manifest(out)["retired"][0]["pending"]
  monkeypatch.setattr(tables.AppendOnlyCsv, "keep_only", original)
  retire.retire(out, "zero")  # trials.csv differs from HEAD now: the entry says where
  (entry,) = _manifest(out)["retired"]
  assert entry["commit"] == head and "pending" not in entry
  assert retire.retired_rows(out, entry)[0] == [r for r in trials if r["controller"] == "zero"]


def test_extract_errors_are_clear(tmp_path, capsys):
  _, out, _, _, _ = _committed_results(tmp_path)
  retire.retire(out, "zero")
  with pytest.raises(SystemExit) as exit_info:
    retire.main(["--out", out, "--extract", "nobody", "--to", str(tmp_path / "x")])
  assert exit_info.value.code == 2
  assert "'nobody' names 0 retired controllers (retired: zero-aaaaaaaaaaaa)" in (
      capsys.readouterr().err)
  entry = dict(retire.find(out, "zero"), commit="0" * 40)
  with pytest.raises(ValueError, match="needs the repository's history"):
    retire.retired_rows(out, entry)
  with pytest.raises(SystemExit) as exit_info:
    retire.main(["--out", out, "--extract", "zero"])
  assert exit_info.value.code == 2
