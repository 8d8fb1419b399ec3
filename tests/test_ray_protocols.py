"""protocols.run on Ray: the same rows as the local executor, and a killed
worker costs no trial and duplicates none (a local Ray of 2 CPUs)."""
import collections
import csv
import os
import sys

import pytest

from agents import ray_runtime
from protocols.trials import controllers, procedures, tables
from protocols import run
from protocols.trials import sweep

FAKE = "protocols.trials.fake_world:make_scene"


def _rows(directory, name="trials.csv"):
  with open(os.path.join(directory, name), newline="") as f:
    return list(csv.DictReader(f))


def _by_key(rows):
  return {tables.row_key(r): r for r in rows}


def _footfalls(directory):
  return collections.Counter(tuple(r.values()) for r in _rows(directory, "footfalls.csv"))


@pytest.mark.slow
def test_ray_writes_the_local_executors_rows(tmp_path, ray_instance):
  study = [procedures.get("gaps", levels=3, trials=3), procedures.get("slopes", levels=2, trials=2)]
  refs = controllers.resolve(["scripted:zero"])
  on_ray = sweep.run(study, refs, str(tmp_path / "ray"), 2, FAKE, progress=False, executor="ray")
  local = sweep.run(study, refs, str(tmp_path / "local"), 1, FAKE, progress=False)
  assert len(on_ray) == len(local) == 13
  assert _by_key(_rows(tmp_path / "ray")) == _by_key(_rows(tmp_path / "local"))
  assert _footfalls(tmp_path / "ray") == _footfalls(tmp_path / "local")
  # Resuming on Ray finds nothing missing and rewrites nothing.
  before = open(tmp_path / "ray" / "trials.csv").read()
  sweep.run(study, refs, str(tmp_path / "ray"), 2, FAKE, progress=False, executor="ray")
  assert open(tmp_path / "ray" / "trials.csv").read() == before


@pytest.mark.slow
def test_a_killed_ray_worker_loses_no_trial_and_duplicates_none(tmp_path, ray_instance):
  import ray_toys  # pylint: disable=import-outside-toplevel
  marker = os.environ[ray_toys.MARKER_VARIABLE]
  assert not os.path.exists(marker)
  study = [procedures.get("gaps", levels=2, trials=4)]
  refs = controllers.resolve(["python:ray_toys:dies_once"])
  sweep.run(study, refs, str(tmp_path / "ray"), 2, FAKE, progress=False, executor="ray")
  assert os.path.exists(marker), "no worker died: the test tested nothing"
  rows = _rows(tmp_path / "ray")
  keys = [tables.row_key(r) for r in rows]
  assert len(keys) == len(set(keys)) == 8
  # The marker now stands: the same controller runs here without dying.
  sweep.run(study, refs, str(tmp_path / "local"), 1, FAKE, progress=False)
  assert _by_key(rows) == _by_key(_rows(tmp_path / "local"))
  assert _footfalls(tmp_path / "ray") == _footfalls(tmp_path / "local")


def test_executor_errors_are_clear(tmp_path, capsys):
  with pytest.raises(SystemExit):
    run.main(["gaps", "--controllers", "scripted:zero", "--address", "auto",
              "--out", str(tmp_path)])
  assert "--address goes with --executor ray" in capsys.readouterr().err
  with pytest.raises(SystemExit):
    run.main(["gaps", "--procedure", "staircase", "--executor", "ray",
              "--controllers", "scripted:zero", "--out", str(tmp_path)])
  assert "no executor but the local one" in capsys.readouterr().err
  with pytest.raises(ValueError, match="executor must be"):
    sweep.run([procedures.get("gaps", levels=1, trials=1)], [], str(tmp_path), 1,
              executor="slurm")


def test_without_ray_installed_the_error_says_how_to_install(monkeypatch, tmp_path):
  monkeypatch.setitem(sys.modules, "ray", None)  # makes `import ray` fail
  with pytest.raises(ImportError, match=r'pip install -e "\.\[ray\]"'):
    ray_runtime.import_ray()
  with pytest.raises(ImportError, match="needs Ray"):
    sweep.run([procedures.get("gaps", levels=1, trials=1)], controllers.resolve(["scripted:zero"]),
              str(tmp_path / "out"), 1, FAKE, progress=False, executor="ray")
  assert not os.path.exists(tmp_path / "out")  # nothing written before the error


@pytest.mark.slow
def test_the_command_runs_on_ray(tmp_path, ray_instance, capsys):
  assert run.main(["gaps", "--executor", "ray", "--workers", "2", "--controllers",
                   "scripted:zero", "--backend", FAKE, "--levels", "2", "--trials", "2",
                   "--out", str(tmp_path), "--no-figure", "--quiet"]) == 0
  assert len(_rows(tmp_path)) == 4
  assert "gaps" in capsys.readouterr().out
