"""The runner on the physics-free stand-in scene: files, resuming, kill -9."""
import collections
import csv
import os
import signal
import subprocess
import sys
import time

import pytest

from protocols.trials import controllers, fake_world, procedures, tables
from protocols import run
from protocols.trials import executor, sweep

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FAKE = "protocols.trials.fake_world:make_scene"
ZERO = controllers.resolve(["scripted:zero"])


def _rows(path):
  with open(path, newline="") as f:
    return list(csv.DictReader(f))


def test_plan_groups_by_level_skips_completed_and_splits_for_workers():
  gaps = procedures.get("gaps", levels=3, trials=4)
  chunks = sweep.plan([gaps], ZERO, completed=set())
  assert [(c.level_index, c.trial_indices) for c in chunks] == [
      (0, (0, 1, 2, 3)), (1, (0, 1, 2, 3)), (2, (0, 1, 2, 3))]
  done = {sweep._key(gaps, 1, "scripted:zero", t) for t in range(4)}
  done.add(sweep._key(gaps, 2, "scripted:zero", 0))
  chunks = sweep.plan([gaps], ZERO, completed=done)
  assert [(c.level_index, c.trial_indices) for c in chunks] == [(0, (0, 1, 2, 3)), (2, (1, 2, 3))]
  one = procedures.get("gaps", levels=1, trials=4)
  split = sweep.plan([one], ZERO, completed=set(), workers=3)
  assert sorted(c.trial_indices for c in split) == [(0,), (1,), (2, 3)]


def test_run_writes_the_tables_and_resumes_without_repeating(tmp_path):
  out = str(tmp_path)
  study = [procedures.get("gaps", levels=3, trials=2),
           procedures.get("bridges", levels=2, trials=2)]
  rows = sweep.run(study, ZERO, out, workers=1, backend=FAKE, progress=False)
  assert len(rows) == 10
  trials = _rows(os.path.join(out, "trials.csv"))
  assert tuple(trials[0]) == tables.TRIAL_COLUMNS
  assert {r["outcome"] for r in trials} <= {"success", "fall", "timeout"}
  assert {r["natural_unit"] for r in trials} == {"m"}
  footfalls = _rows(os.path.join(out, "footfalls.csv"))
  per_trial = collections.Counter(tables.row_key(r) for r in footfalls)
  assert all(per_trial[tables.row_key(r)] == int(r["footfall_count"]) for r in trials)
  before = open(os.path.join(out, "trials.csv")).read()
  again = sweep.run(study, ZERO, out, workers=1, backend=FAKE, progress=False)
  assert len(again) == 10 and open(os.path.join(out, "trials.csv")).read() == before
  summary = sweep.summary(rows)
  assert "gaps" in summary and "0.8-1.0" in summary


def test_cli_errors_are_clear(tmp_path, capsys):
  with pytest.raises(SystemExit) as exit_info:
    run.main(["gaps", "--controllers", "scripted:dance", "--out", str(tmp_path)])
  assert exit_info.value.code == 2
  assert "unknown scripted controller" in capsys.readouterr().err
  with pytest.raises(SystemExit):
    run.main(["stairs"])


def test_progress_text():
  progress = sweep.Progress(total=10, done=4, enabled=False)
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


@pytest.mark.slow
def test_kill_9_mid_run_then_rerun_loses_repeats_and_duplicates_nothing(tmp_path):
  out = str(tmp_path / "killed")
  trials_csv = os.path.join(out, "trials.csv")
  runner = subprocess.Popen(_command(out, "protocols.trials.fake_world:make_slow_scene"), cwd=ROOT,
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
  sweep.run([procedures.get("gaps", levels=4, trials=10)], ZERO, fresh, 1, FAKE, progress=False)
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

  monkeypatch.setattr(executor.agents, "import_entry", lambda backend, *what: recording_scene)
  refs = {"zero": controllers.ZeroController(), "seeing": _SeeingController()}
  monkeypatch.setattr(executor.controllers_lib, "load", lambda ref: refs[ref.name])
  worker = executor.Worker("unused")
  procedure = procedures.get("slopes", levels=2, trials=1)
  for name in ("zero", "seeing"):
    ref = controllers.ControllerRef(name, "scripted:zero", "x")
    chunk = executor.Chunk(procedure, ref, 0, (0,))
    list(worker.run(chunk))
  assert calls == [("blind", ()), ("blind", ({"observe_velocity": True},))]


class _EveryLevelScene(fake_world.FakeScene):
  """A stand-in that, like the world's scene, takes each trial's level from its spec."""
  serves_every_level = True


def test_a_worker_compiles_a_scene_per_interface_or_per_level_and_interface(monkeypatch):
  """Chunks alternating between two controller interfaces over three levels:
  a scene that serves every level is compiled once per interface, any other
  once per level and interface, and a kept one is reused, not rebuilt."""
  chunks = [("zero", 0), ("seeing", 0), ("zero", 1), ("seeing", 1), ("zero", 2), ("zero", 1)]
  # Kept at most Worker.MAX_SCENES = 4: level 2's scene pushes out level 0's.
  for every_level, want in ((False, [("blind", 0), ("seeing", 0), ("blind", 1), ("seeing", 1),
                                     ("blind", 2)]),
                            (True, [("blind", 0), ("seeing", 0)])):
    built = []

    def scene(procedure, level_index, task_name="blind", *options, every_level=every_level):
      built.append(("seeing" if options else task_name, level_index))
      kind = _EveryLevelScene if every_level else fake_world.FakeScene
      return kind(procedure.apparatus, float(procedure.difficulties[level_index]))

    monkeypatch.setattr(executor.agents, "import_entry", lambda backend, *what: scene)
    refs = {"zero": controllers.ZeroController(), "seeing": _SeeingController()}
    monkeypatch.setattr(executor.controllers_lib, "load", lambda ref: refs[ref.name])
    worker = executor.Worker("unused")
    procedure = procedures.get("slopes", levels=3, trials=1)
    for name, level in chunks:
      ref = controllers.ControllerRef(name, "scripted:zero", "x")
      (result,) = worker.run(executor.Chunk(procedure, ref, level, (0,)))
      assert result.spec.level_index == level
    assert built == want


def test_a_second_writer_of_the_same_directory_is_refused(tmp_path, capsys):
  # Two runs appending to one directory would run and write the same trials twice.
  out = str(tmp_path)
  gaps = procedures.get("gaps", levels=1, trials=1)
  with tables.exclusive(out):
    with pytest.raises(ValueError, match="another run is writing"):
      sweep.run([gaps], ZERO, out, workers=1, backend=FAKE, progress=False)
    with pytest.raises(SystemExit) as exit_info:
      run.main(["gaps", "--controllers", "scripted:zero", "--out", out, "--quiet",
                "--backend", FAKE, "--no-figure"])
    assert exit_info.value.code == 2
    assert "another run is writing" in capsys.readouterr().err
    assert not os.path.exists(os.path.join(out, "trials.csv"))  # refused before any write
  assert len(sweep.run([gaps], ZERO, out, workers=1, backend=FAKE, progress=False)) == 1
  assert os.listdir(out) and not [n for n in os.listdir(out) if "lock" in n]


def test_the_lock_dies_with_its_holder(tmp_path):
  out = str(tmp_path)
  holder = subprocess.Popen(
      [sys.executable, "-c", "import sys, time; from protocols.trials import tables\n"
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


# --- Faults: bad --out, empty --controllers, a broken controller mended. -------------

def _fails_cleanly(capsys, argv, message):
  """run.main exits 2 with `message` on stderr, and no traceback."""
  with pytest.raises(SystemExit) as exit_info:
    run.main(argv)
  assert exit_info.value.code == 2
  err = capsys.readouterr().err
  assert message in err and "Traceback" not in err, err
  return err


def test_an_out_that_cannot_be_a_directory_is_a_clear_error(tmp_path, capsys):
  plain_file = tmp_path / "F"
  plain_file.write_text("x\n")
  base = ["gaps", "--controllers", "scripted:zero", "--backend", FAKE, "--levels", "1",
          "--trials", "1", "--no-figure", "--quiet", "--out"]
  _fails_cleanly(capsys, base + [str(plain_file)], "is a file, not a directory")
  assert plain_file.read_text() == "x\n"
  for unwritable in ("/proc/cassie-suite-results", "/sys/cassie-suite-results"):
    err = _fails_cleanly(capsys, base + [unwritable], unwritable)
    assert err.startswith("protocols.run: ")
    assert not os.path.exists(unwritable)


def test_empty_controllers_are_an_error_not_every_controller(tmp_path, capsys, monkeypatch):
  (tmp_path / "shipped").mkdir()  # were "" every controller, it would be none of these
  monkeypatch.setenv(controllers.CONTROLLERS_VARIABLE, str(tmp_path / "shipped"))
  base = ["gaps", "--backend", FAKE, "--out", str(tmp_path / "out"), "--quiet", "--no-figure"]
  _fails_cleanly(capsys, base + ["--controllers", ""], "--controllers is empty")
  _fails_cleanly(capsys, base + ["--controllers", "scripted:zero,"], "empty")
  assert not os.path.exists(tmp_path / "out")  # refused: nothing written


def _outside_controller(directory, action_size):
  """A controller directory whose build fails while action_size is negative."""
  from agents.controllers import composition  # pylint: disable=import-outside-toplevel
  os.makedirs(directory, exist_ok=True)
  composition.write_spec(directory, {"root": {
      "kind": "python", "entry": "protocols.trials.controllers:ZeroController",
      "args": {"action_size": action_size}}})
  return directory


@pytest.mark.slow
@pytest.mark.parametrize("workers", [1, 2])
def test_a_run_that_failed_on_a_broken_controller_does_not_block_the_mended_one(
    tmp_path, capsys, workers):
  broken = _outside_controller(str(tmp_path / "controllers" / "broken"), -1)
  out = str(tmp_path / "out")
  argv = ["gaps", "--controllers", broken, "--backend", FAKE, "--levels", "2", "--trials",
          "1", "--workers", str(workers), "--out", out, "--quiet", "--no-figure"]
  _fails_cleanly(capsys, argv, "negative")
  assert not os.path.exists(out)  # nothing left behind: no manifest, no header-only tables
  # Beside a good controller: the good one's rows stay, the broken one leaves no checksum.
  _fails_cleanly(capsys, argv[:2] + [f"scripted:zero,{broken}"] + argv[3:], "negative")
  trials_csv = os.path.join(out, "trials.csv")  # zero's rows, if any came before the failure
  assert {r["controller"] for r in (_rows(trials_csv) if os.path.exists(trials_csv) else [])
          } <= {"scripted:zero"}
  _outside_controller(broken, 10)  # mended: another checksum
  assert run.main(argv[:2] + [f"scripted:zero,{broken}"] + argv[3:]) == 0
  rows = _rows(os.path.join(out, "trials.csv"))
  assert sorted((r["controller"], r["level_index"]) for r in rows) == [
      ("broken", "0"), ("broken", "1"), ("scripted:zero", "0"), ("scripted:zero", "1")]


def test_a_manifest_entry_without_rows_does_not_refuse_a_changed_controller(tmp_path):
  # A directory written before the fix: a checksum recorded, no row of it.
  out = str(tmp_path)
  gaps = procedures.get("gaps", levels=1, trials=1)
  stale = controllers.ControllerRef("scripted:zero", "scripted:zero", "0" * 64)
  from protocols.trials import manifest  # pylint: disable=import-outside-toplevel
  manifest.update(os.path.join(out, "manifest.json"), manifest.build([gaps], [stale], FAKE))
  assert len(sweep.run([gaps], ZERO, out, workers=1, backend=FAKE, progress=False)) == 1
  changed = [controllers.ControllerRef("scripted:zero", "scripted:zero", "1" * 64)]
  with pytest.raises(ValueError, match="has changed"):  # now it has rows
    sweep.run([gaps], changed, out, workers=1, backend=FAKE, progress=False)


# --- Replication seeds. -----------------------------------------------------------------

def _seeded(out, seed):
  argv = ["gaps", "--controllers", "scripted:zero", "--backend", FAKE, "--levels", "3",
          "--trials", "2", "--workers", "1", "--out", out, "--quiet", "--no-figure"]
  return run.main(argv + (["--seed", str(seed)] if seed is not None else []))


def test_a_replication_seed_gives_fresh_trials_recorded_and_never_mixed(tmp_path, capsys):
  import json  # pylint: disable=import-outside-toplevel
  from protocols.watching import replay  # pylint: disable=import-outside-toplevel
  default, again, replication = (str(tmp_path / n) for n in ("default", "zero", "one"))
  assert _seeded(default, None) == 0 and _seeded(again, 0) == 0 and _seeded(replication, 1) == 0
  seeds = lambda d: [r["seed"] for r in _rows(os.path.join(d, "trials.csv"))]
  assert seeds(again) == seeds(default)  # --seed 0 is the default: the study's seeds
  gaps = procedures.get("gaps", levels=3, trials=2)
  assert seeds(default) == [str(gaps.trial(l, t).seed) for l in range(3) for t in range(2)]
  assert len(set(seeds(replication))) == 6 and not set(seeds(replication)) & set(seeds(default))
  with open(os.path.join(replication, "manifest.json")) as f:
    written = json.load(f)
  assert written["seed"] == 1 and written["runs"][-1]["seed"] == 1
  # Another seed into the same directory is refused, before anything is written.
  before = open(os.path.join(replication, "trials.csv")).read()
  with pytest.raises(SystemExit) as exit_info:
    _seeded(replication, 2)
  assert exit_info.value.code == 2 and "--seed" in capsys.readouterr().err
  with pytest.raises(SystemExit):
    _seeded(default, 1)
  assert open(os.path.join(replication, "trials.csv")).read() == before
  with pytest.raises(SystemExit):
    run.main(["gaps", "--seed", "-1"])
  # A seed-1 trial replays exactly, seed included.
  results = replay.Results(replication)
  rows = replay.select(results.trials, "gaps", "scripted:zero")
  assert [r.differences for r in replay.replay(results, rows)] == [()] * 6


# --- The main job's controllers. --------------------------------------------------------

def test_the_main_job_tests_the_base_against_the_controllers_trained_for_the_run(
    tmp_path, monkeypatch):
  from agents.controllers import composition  # pylint: disable=import-outside-toplevel
  names = ["blind", "framework_blind", "visual_multi", "visual_single_gaps",
           "visual_single_slopes", "visual_standard"]
  for name in names:
    directory = tmp_path / name
    directory.mkdir()
    (directory / "params.npz").write_bytes(name.encode())
    composition.write_spec(str(directory), {"root": {"kind": "network", "file": "params.npz"}})
  monkeypatch.setenv(controllers.CONTROLLERS_VARIABLE, str(tmp_path))
  assert [r.name for r in run.controller_refs(None, ["slopes"])] == [
      "framework_blind", "visual_single_slopes"]
  assert [r.name for r in run.controller_refs("all", ["slopes"])] == names
  with pytest.raises(ValueError, match="visual_single_dropoffs"):  # not shipped here
    run.controller_refs(None, list(procedures.NAMES))
  monkeypatch.delenv(controllers.CONTROLLERS_VARIABLE)
  # The checkout's own: the base and slopes' own for slopes; for 'all' the
  # four obstacles' own and visual_multi, trained on all four.
  assert [r.name for r in run.controller_refs(None, ["slopes"])] == [
      "framework_blind", "visual_single_slopes"]
  assert [r.name for r in run.controller_refs(None, list(procedures.NAMES))] == [
      "framework_blind", "visual_single_slopes", "visual_single_dropoffs",
      "visual_single_gaps", "visual_single_bridges", "visual_multi"]
  shipped = sorted(d for d in os.listdir(os.path.join(ROOT, "controllers"))
                   if os.path.isfile(os.path.join(ROOT, "controllers", d, "controller.json")))
  assert [r.name for r in run.controller_refs("all", ["slopes"])] == shipped


def test_backends_named_before_the_rooms_still_resolve():
  # Manifests written before protocols/ had rooms record the old names;
  # replay imports what they record.
  old = "protocols" + ".fake_world:make_scene"
  assert executor.scene_factory(old) is fake_world.make_scene
  assert executor.scene_factory("protocols.trials.fake_world:make_scene") is fake_world.make_scene
  with pytest.raises(ValueError, match="entry point"):
    executor.scene_factory("protocols.nowhere:make_scene")
