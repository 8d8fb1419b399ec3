"""Replaying recorded trials: exact reproduction, mismatches named, picking, filming."""
import csv
import json
import os
import subprocess
import sys

import pytest

from protocols.trials import controllers, procedures, tables
from protocols.watching import film, replay
from protocols.trials import sweep

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FAKE = "protocols.trials.fake_world:make_scene"
ZERO = controllers.resolve(["scripted:zero"])


@pytest.fixture(scope="module")
def fake_results(tmp_path_factory):
  """A tiny stand-in run: gaps, 3 levels x 2 trials (falls and successes)."""
  out = str(tmp_path_factory.mktemp("fake"))
  sweep.run([procedures.get("gaps", levels=3, trials=2)], ZERO, out, 1, FAKE, progress=False)
  return out


@pytest.fixture(scope="module")
def world_results(tmp_path_factory):
  """Two world trials of scripted:zero (it sags and falls within a second)."""
  pytest.importorskip("cassie_suite")
  out = str(tmp_path_factory.mktemp("world"))
  sweep.run([procedures.get("gaps", levels=2, trials=1)], ZERO, out, 1, sweep.DEFAULT_BACKEND,
            progress=False)
  return out


def _rewrite(path, change):
  """Rewrites a CSV with change(row) applied to each row (a dict of strings)."""
  with open(path, newline="") as f:
    reader = csv.DictReader(f)
    columns, rows = reader.fieldnames, list(reader)
  for row in rows:
    change(row)
  with open(path, "w", newline="") as f:
    writer = csv.DictWriter(f, columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)


def _copy(directory, tmp_path):
  for name in ("trials.csv", "footfalls.csv", "manifest.json"):
    with open(os.path.join(directory, name)) as source, open(tmp_path / name, "w") as target:
      target.write(source.read())
  return str(tmp_path)


def test_every_fake_world_trial_replays_exactly(fake_results):
  results = replay.Results(fake_results)
  rows = replay.select(results.trials, "gaps", "scripted:zero")
  assert len(rows) == 6
  replayed = list(replay.replay(results, rows))
  assert [r.differences for r in replayed] == [()] * 6
  assert {r.result.ending.outcome for r in replayed} == {"success", "fall"}
  for item in replayed:
    replay.check(item, results)  # raises on a difference


def test_a_tampered_end_time_is_a_mismatch_naming_the_field(fake_results, tmp_path):
  directory = _copy(fake_results, tmp_path)

  def later(row):
    if (row["level_index"], row["trial_index"]) == ("2", "1"):
      row["end_time"] = repr(float(row["end_time"]) + 0.02)
  _rewrite(os.path.join(directory, "trials.csv"), later)
  results = replay.Results(directory)
  rows = replay.select(results.trials, "gaps", "scripted:zero", level=2, trial_index=1)
  item = next(replay.replay(results, rows))
  assert [d.split(":")[0] for d in item.differences] == ["end_time"]
  with pytest.raises(replay.Mismatch, match=r"end_time: recorded '[\d.]+', replayed") as error:
    replay.check(item, results)
  assert "checksum" in str(error.value)  # what may explain it is said
  code = replay.main([directory, "--procedure", "gaps", "--controller", "scripted:zero"])
  assert code == 1


def test_a_tampered_footfall_and_a_changed_controller_are_named(fake_results, tmp_path):
  directory = _copy(fake_results, tmp_path)

  def moved(row):
    if (row["level_index"], row["trial_index"], row["footfall_index"]) == ("0", "0", "3"):
      row["x"] = "9.5"
  _rewrite(os.path.join(directory, "footfalls.csv"), moved)
  with open(os.path.join(directory, "manifest.json")) as f:
    manifest = json.load(f)
  manifest["controllers"]["scripted:zero"]["sha256"] = "0" * 64
  with open(os.path.join(directory, "manifest.json"), "w") as f:
    json.dump(manifest, f)
  results = replay.Results(directory)
  item = next(replay.replay(results, replay.select(results.trials, "gaps", "scripted:zero",
                                                   level=0, trial_index=0)))
  replayed_x = repr(round(item.result.footfalls[3].x, 6))
  assert item.differences == (f"footfall 3 x: recorded '9.5', replayed {replayed_x!r}",)
  with pytest.raises(replay.Mismatch, match="has changed since the run: sha256 000000000000"):
    replay.check(item, results)


def test_measurements_replay_at_the_precision_they_were_recorded_with(fake_results, tmp_path):
  # Rows written at full precision (before footfalls were recorded to 6
  # decimals) replay; a cell rounded any other way does not.
  directory = _copy(fake_results, tmp_path)
  results = replay.Results(directory)
  item = next(replay.replay(results, replay.select(results.trials, "gaps", "scripted:zero",
                                                   level=0, trial_index=0)))
  assert item.differences == ()
  full = {(str(r["footfall_index"])): r for r in tables.footfall_rows(item.result, decimals=None)}
  assert full["3"]["x"] != round(full["3"]["x"], 6)  # the test would test nothing

  def old_format(row):
    if (row["level_index"], row["trial_index"]) == ("0", "0"):
      row["x"] = repr(full[row["footfall_index"]]["x"])
  _rewrite(os.path.join(directory, "footfalls.csv"), old_format)
  full_trial = tables.trial_row(item.result, decimals=None)
  assert full_trial["end_x"] != round(full_trial["end_x"], 6)

  def old_trial(row):
    if (row["level_index"], row["trial_index"]) == ("0", "0"):
      row["end_x"] = repr(full_trial["end_x"])
  _rewrite(os.path.join(directory, "trials.csv"), old_trial)
  results = replay.Results(directory)
  item = next(replay.replay(results, replay.select(results.trials, "gaps", "scripted:zero",
                                                   level=0, trial_index=0)))
  assert item.differences == ()

  def five_places(row):
    if (row["level_index"], row["trial_index"], row["footfall_index"]) == ("0", "0", "3"):
      row["x"] = repr(round(full["3"]["x"], 5))
  _rewrite(os.path.join(directory, "footfalls.csv"), five_places)
  results = replay.Results(directory)
  item = next(replay.replay(results, replay.select(results.trials, "gaps", "scripted:zero",
                                                   level=0, trial_index=0)))
  assert [d.split(":")[0] for d in item.differences] == ["footfall 3 x"]


def test_trials_are_picked_by_outcome_level_and_count(fake_results):
  rows = replay.Results(fake_results).trials
  falls = replay.select(rows, "gaps", "scripted:zero", outcome="fall")
  assert falls and {r["outcome"] for r in falls} == {"fall"}
  keys = [(int(r["level_index"]), int(r["trial_index"])) for r in falls]
  assert keys == sorted(keys)
  assert replay.select(rows, "gaps", "scripted:zero", outcome="fall", first=1) == falls[:1]
  at_zero = replay.select(rows, "gaps", "scripted:zero", level=0)
  assert [r["trial_index"] for r in at_zero] == ["0", "1"]
  with pytest.raises(ValueError, match="give --level with --trial"):
    replay.select(rows, "gaps", "scripted:zero", trial_index=1)
  with pytest.raises(ValueError, match=r"controller 'blind'; there are \['scripted:zero'\]"):
    replay.select(rows, "gaps", "blind")
  with pytest.raises(ValueError, match="no gaps trial of 'scripted:zero' with level_index 7"):
    replay.select(rows, "gaps", "scripted:zero", level=7)
  with pytest.raises(ValueError, match="no 'slopes' trials"):
    replay.select(rows, "slopes", "scripted:zero")


def test_the_command_replays_picked_trials_and_refuses_bad_input(fake_results, capsys):
  args = [fake_results, "--procedure", "gaps", "--controller", "scripted:zero"]
  assert replay.main(args + ["--outcome", "fall", "--first", "2"]) == 0
  lines = capsys.readouterr().out.splitlines()
  assert len(lines) == 2 and all(line.endswith("reproduced") for line in lines)
  with pytest.raises(SystemExit) as exit_info:
    replay.main(args + ["--level", "0", "--trial", "0", "--filmstrip", "x.png"])
  assert exit_info.value.code == 2
  assert "filming needs a scene with physics" in capsys.readouterr().err
  with pytest.raises(SystemExit):
    replay.main([os.path.dirname(fake_results), "--procedure", "gaps", "--controller", "x"])
  assert "is not a results directory" in capsys.readouterr().err


def test_the_manifests_procedure_is_the_one_run():
  gaps = procedures.get("gaps", levels=3, trials=2)
  entry = json.loads(json.dumps(gaps.as_dict()))  # as manifest.json holds it
  assert replay.procedure_from_manifest(entry) == gaps
  with pytest.raises(ValueError, match="does not match this code's Procedure"):
    replay.procedure_from_manifest(dict(entry, gravity=9.8))


def test_films_name_their_trials_and_count_their_frames():
  both = film.Film(video="out/a.mp4", filmstrip="b.png")
  named = both.for_trial({"level_index": "3", "trial_index": "1"})
  assert (named.video, named.filmstrip) == ("out/a-L3-T1.mp4", "b-L3-T1.png")
  assert film.video_frame_count(48, 0.02, 25.0) == 25  # steps 0, 2, ..., 48
  assert film.video_frame_count(49, 0.02, 25.0) == 25
  with pytest.raises(ValueError, match="multiples of 16"):
    film.Film(video="a.mp4", width=100, height=96)
  with pytest.raises(ValueError, match="needs a video or a filmstrip"):
    film.Film()


def test_world_trials_of_the_zero_controller_replay_exactly(world_results):
  results = replay.Results(world_results)
  rows = replay.select(results.trials, "gaps", "scripted:zero", outcome="fall")
  assert len(rows) == 2  # both levels: it falls before reaching any edge
  for item in replay.replay(results, rows):
    assert item.differences == (), item.differences
    assert item.result.footfalls  # the standing pose's contacts at least


@pytest.mark.slow
def test_a_world_trial_is_filmed_as_a_filmstrip_and_a_video(world_results, tmp_path):
  strip, video = tmp_path / "strip.png", tmp_path / "trial.mp4"
  with_video = True
  try:
    import imageio_ffmpeg  # pylint: disable=import-outside-toplevel
  except ImportError:
    with_video = False  # the "video" extra is not installed: the filmstrip only
  command = [sys.executable, "-m", "protocols.replay", world_results, "--procedure", "gaps",
             "--controller", "scripted:zero", "--level", "1", "--trial", "0",
             "--filmstrip", str(strip), "--size", "160", "96", "--every", "0.3"]
  if with_video:
    command += ["--video", str(video)]
  failures = []
  # Software OSMesa first, then EGL (conftest disables GL in this process).
  for backend in ("osmesa", "egl"):
    done = subprocess.run(command, cwd=ROOT, env=dict(os.environ, MUJOCO_GL=backend),
                          capture_output=True, text=True, timeout=120, check=False)
    if done.returncode != replay.NO_GL:
      break
    failures.append(done.stderr.strip())
  else:
    pytest.skip("no OpenGL for offscreen MuJoCo rendering (apt-get install -y libosmesa6): "
                + "; ".join(failures))
  assert done.returncode == 0, done.stderr
  assert "reproduced" in done.stdout  # filming does not change the trial
  with open(strip, "rb") as f:
    assert f.read(8) == b"\x89PNG\r\n\x1a\n"
  assert strip.stat().st_size > 5000
  if with_video:
    steps = int(replay.select(replay.Results(world_results).trials, "gaps", "scripted:zero",
                              level=1, trial_index=0)[0]["control_steps"])
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(video))
    assert frames == film.video_frame_count(steps, 0.02, 25.0)


def test_a_trial_of_a_checkpoint_file_replays_and_a_gone_one_is_named(
    fake_results, tmp_path, monkeypatch):
  """A snapshot's rows (the controller a .npz file) replay while the file is
  there; when it is gone, the error names it."""
  directory = _copy(fake_results, tmp_path)
  snapshot = tmp_path / "snapshots" / "262144.npz"
  snapshot.parent.mkdir()
  snapshot.write_bytes(b"a snapshot")
  with open(os.path.join(directory, "manifest.json")) as f:
    manifest = json.load(f)
  manifest["controllers"]["scripted:zero"]["source"] = str(snapshot)
  with open(os.path.join(directory, "manifest.json"), "w") as f:
    json.dump(manifest, f)
  built = []

  def load(ref):
    built.append(ref.source)
    return controllers.ZeroController()

  monkeypatch.setattr(replay.executor.controllers_lib, "load", load)
  results = replay.Results(directory)
  rows = replay.select(results.trials, "gaps", "scripted:zero")
  assert all(not r.differences for r in replay.replay(results, rows))
  assert built == [str(snapshot)]  # built once for all six rows
  snapshot.unlink()
  with pytest.raises(ValueError, match="262144.npz, which is gone"):
    list(replay.replay(results, rows))
