"""The runner on the physics-free stand-in scene: files, resuming, kill -9."""
import collections
import csv
import os
import signal
import subprocess
import sys
import time

import pytest

from protocols import controllers, fake_world, procedures, run, tables

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FAKE = "protocols.fake_world:make_scene"
ZERO = controllers.resolve(["scripted:zero"])


def _rows(path):
  with open(path, newline="") as f:
    return list(csv.DictReader(f))


def test_plan_groups_by_level_skips_completed_and_splits_for_workers():
  gaps = procedures.get("gaps", levels=3, trials=4)
  chunks = run.plan([gaps], ZERO, completed=set())
  assert [(c.level_index, c.trial_indices) for c in chunks] == [
      (0, (0, 1, 2, 3)), (1, (0, 1, 2, 3)), (2, (0, 1, 2, 3))]
  done = {run._key(gaps, 1, "scripted:zero", t) for t in range(4)}
  done.add(run._key(gaps, 2, "scripted:zero", 0))
  chunks = run.plan([gaps], ZERO, completed=done)
  assert [(c.level_index, c.trial_indices) for c in chunks] == [(0, (0, 1, 2, 3)), (2, (1, 2, 3))]
  one = procedures.get("gaps", levels=1, trials=4)
  split = run.plan([one], ZERO, completed=set(), workers=3)
  assert sorted(c.trial_indices for c in split) == [(0,), (1,), (2, 3)]


def test_run_writes_the_tables_and_resumes_without_repeating(tmp_path):
  out = str(tmp_path)
  study = [procedures.get("gaps", levels=3, trials=2),
           procedures.get("bridges", levels=2, trials=2)]
  rows = run.run(study, ZERO, out, workers=1, backend=FAKE, progress=False)
  assert len(rows) == 10
  trials = _rows(os.path.join(out, "trials.csv"))
  assert tuple(trials[0]) == tables.TRIAL_COLUMNS
  assert {r["outcome"] for r in trials} <= {"success", "fall", "timeout"}
  assert {r["natural_unit"] for r in trials} == {"m"}
  footfalls = _rows(os.path.join(out, "footfalls.csv"))
  per_trial = collections.Counter(tables.row_key(r) for r in footfalls)
  assert all(per_trial[tables.row_key(r)] == int(r["footfall_count"]) for r in trials)
  before = open(os.path.join(out, "trials.csv")).read()
  again = run.run(study, ZERO, out, workers=1, backend=FAKE, progress=False)
  assert len(again) == 10 and open(os.path.join(out, "trials.csv")).read() == before
  summary = run.summary(rows)
  assert "gaps" in summary and "0.8-1.0" in summary


def test_cli_errors_are_clear(tmp_path, capsys):
  with pytest.raises(SystemExit) as exit_info:
    run.main(["gaps", "--controllers", "scripted:dance", "--out", str(tmp_path)])
  assert exit_info.value.code == 2
  assert "unknown scripted controller" in capsys.readouterr().err
  with pytest.raises(SystemExit):
    run.main(["stairs"])


def test_progress_text():
  progress = run.Progress(total=10, done=4, enabled=False)
  assert progress.text().startswith("[############..................] 4/10 trials")


def _command(out, backend):
  return [sys.executable, "-m", "protocols.run", "gaps", "--controllers", "scripted:zero",
          "--backend", backend, "--levels", "4", "--trials", "10", "--workers", "2",
          "--out", out, "--no-figure", "--quiet"]


def _alive(group):
  try:
    os.killpg(group, 0)
    return True
  except ProcessLookupError:
    return False


def test_kill_9_mid_run_then_rerun_loses_repeats_and_duplicates_nothing(tmp_path):
  out = str(tmp_path / "killed")
  trials_csv = os.path.join(out, "trials.csv")
  runner = subprocess.Popen(_command(out, "protocols.fake_world:make_slow_scene"), cwd=ROOT,
                            start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
  try:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and runner.poll() is None:
      if os.path.exists(trials_csv) and len(_rows(trials_csv)) >= 8:
        break
      time.sleep(0.05)
    assert runner.poll() is None, runner.stderr.read().decode()
    os.kill(runner.pid, signal.SIGKILL)  # the runner only: its workers must follow
    runner.wait()
    deadline = time.monotonic() + 10
    while _alive(runner.pid) and time.monotonic() < deadline:
      time.sleep(0.05)
    assert not _alive(runner.pid), "workers outlived their runner"
  finally:
    if _alive(runner.pid):
      os.killpg(runner.pid, signal.SIGKILL)
    runner.stderr.close()
  first = _rows(trials_csv)
  assert 8 <= len(first) < 40
  # Make the worst case certain: a torn last row and an orphan footfall.
  with open(trials_csv, "a") as f:
    f.write("gaps,gap,4,3,1.0,")
  missing = next(t for t in range(10) if ("3", str(t)) not in
                 {(r["level_index"], r["trial_index"]) for r in first})
  orphan = dict(_rows(os.path.join(out, "footfalls.csv"))[0], level_index="3",
                trial_index=str(missing))
  tables.AppendOnlyCsv(os.path.join(out, "footfalls.csv"), tables.FOOTFALL_COLUMNS).append([orphan])

  subprocess.run(_command(out, FAKE), cwd=ROOT, check=True, capture_output=True, timeout=120)
  resumed = _rows(trials_csv)
  assert resumed[:len(first)] == first  # nothing repeated or rewritten
  keys = [tables.row_key(r) for r in resumed]
  assert len(keys) == len(set(keys)) == 40

  # The same rows as one uninterrupted run.
  fresh = str(tmp_path / "fresh")
  run.run([procedures.get("gaps", levels=4, trials=10)], ZERO, fresh, 1, FAKE, progress=False)
  by_key = lambda rows: {tables.row_key(r): r for r in rows}
  assert by_key(resumed) == by_key(_rows(os.path.join(fresh, "trials.csv")))
  footfalls = lambda d: collections.Counter(
      tuple(r.values()) for r in _rows(os.path.join(d, "footfalls.csv")))
  assert footfalls(out) == footfalls(fresh)


class _SeeingController(controllers.ZeroController):
  task_options = {"observe_velocity": True}


def test_a_worker_builds_each_scene_with_its_controllers_task_options(monkeypatch):
  calls = []

  def recording_scene(procedure, level_index, task_name="blind", *options):
    calls.append((task_name, options))
    return fake_world.make_scene(procedure, level_index)

  monkeypatch.setattr(run, "_import", lambda backend: recording_scene)
  refs = {"zero": controllers.ZeroController(), "seeing": _SeeingController()}
  monkeypatch.setattr(run.controllers_lib, "load", lambda ref: refs[ref.name])
  worker = run._Worker("unused")  # pylint: disable=protected-access
  procedure = procedures.get("slopes", levels=2, trials=1)
  for name in ("zero", "seeing"):
    ref = controllers.ControllerRef(name, "scripted:zero", "x")
    chunk = run.Chunk(procedure, ref, 0, (0,))
    list(worker.run(chunk))
  assert calls == [("blind", ()), ("blind", ({"observe_velocity": True},))]


def test_a_second_writer_of_the_same_directory_is_refused(tmp_path, capsys):
  # Two runs appending to one directory would run and write the same trials twice.
  out = str(tmp_path)
  gaps = procedures.get("gaps", levels=1, trials=1)
  with tables.exclusive(out):
    with pytest.raises(ValueError, match="another run is writing"):
      run.run([gaps], ZERO, out, workers=1, backend=FAKE, progress=False)
    with pytest.raises(SystemExit) as exit_info:
      run.main(["gaps", "--controllers", "scripted:zero", "--out", out, "--quiet",
                "--backend", FAKE, "--no-figure"])
    assert exit_info.value.code == 2
    assert "another run is writing" in capsys.readouterr().err
    assert not os.path.exists(os.path.join(out, "trials.csv"))  # refused before any write
  assert len(run.run([gaps], ZERO, out, workers=1, backend=FAKE, progress=False)) == 1
  assert os.listdir(out) and not [n for n in os.listdir(out) if "lock" in n]


def test_the_lock_dies_with_its_holder(tmp_path):
  out = str(tmp_path)
  holder = subprocess.Popen(
      [sys.executable, "-c", "import sys, time; from protocols import tables\n"
       "with tables.exclusive(sys.argv[1]):\n  print('held', flush=True); time.sleep(60)", out],
      cwd=ROOT, stdout=subprocess.PIPE, text=True)
  try:
    assert holder.stdout.readline().strip() == "held"
    with pytest.raises(ValueError, match="another run"):
      with tables.exclusive(out):
        pass
  finally:
    holder.kill()
    holder.wait()
  with tables.exclusive(out):  # kill -9 released it
    pass
