"""tools/drop_training_state.py: a shipped controller as its policy alone,
its results' checksums migrated, its unused snapshots left to history."""
import importlib.util
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import agents
from agents.controllers import checkpoint
from agents.controllers import composition
from agents.training import trainer
import toy_envs

TOOLS = pathlib.Path(__file__).resolve().parents[1] / "tools"
sys.path.insert(0, str(TOOLS))  # the tool imports ship_controller beside it
_spec = importlib.util.spec_from_file_location("drop_training_state",
                                               TOOLS / "drop_training_state.py")
drop = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(drop)
import ship_controller  # pylint: disable=wrong-import-position,wrong-import-order


def _git(repo, *arguments):
  subprocess.run(("git", "-c", "user.name=test", "-c", "user.email=test@example.org",
                  "-c", "commit.gpgsign=false") + arguments, cwd=repo, check=True,
                 capture_output=True)


def _actions(path, seed=5, steps=8):
  controller, env = agents.load_controller(path), toy_envs.PointMass(seed=seed)
  timestep, taken = env.reset(), []
  for _ in range(steps):
    taken.append(controller.act(timestep))
    timestep = env.step(taken[-1])
  return np.array(taken)


def test_a_controller_keeps_its_actions_and_its_results_their_provenance(tmp_path, monkeypatch):
  run, repo = str(tmp_path / "run"), tmp_path / "repo"
  config = toy_envs.tiny_config(num_envs=2, rollout_length=32, sequence_length=16)
  trainer.train(toy_envs.PointMass, "point_mass", config, run, 192, seed=0, num_workers=0,
                eval_episodes=0, show_progress=False, log=lambda _: None, snapshot_samples=64)
  shipped = str(repo / "controllers" / "walker")
  ship_controller.ship(run, shipped, snapshots_kept=3)
  assert sorted(os.listdir(os.path.join(shipped, "snapshots"))) == ["128.npz", "192.npz", "64.npz"]
  old_sha, before = composition.checksum(shipped), _actions(shipped)
  results = repo / "results"
  os.makedirs(results)
  named = {"walker": {"name": "walker", "source": "controllers/walker", "sha256": old_sha},
           "walker@64": {"name": "walker@64", "source": "controllers/walker/snapshots/64.npz",
                         "sha256": checkpoint.file_sha256(os.path.join(shipped, "snapshots", "64.npz"))},
           "other": {"name": "other", "source": "elsewhere", "sha256": "f" * 64}}
  with open(results / "manifest.json", "w") as f:
    json.dump({"controllers": named, "runs": []}, f)
  _git(repo, "init", "-q")
  _git(repo, "add", "-A")
  _git(repo, "commit", "-q", "-m", "shipped")
  monkeypatch.chdir(repo)  # relative paths, as the manifests' sources are
  assert drop.main(["controllers/walker", "--results", "results", "--drop-unused-snapshots"]) == 0

  flat, _ = checkpoint.load(os.path.join(shipped, "checkpoint.npz"))
  assert not any(k.startswith(("params/critic/", "opt_state/")) for k in flat)
  # The final snapshot's bytes: git stores no new blob for it.
  with open(os.path.join(shipped, "checkpoint.npz"), "rb") as f:
    data = f.read()
  head = subprocess.run(["git", "show", "HEAD:controllers/walker/snapshots/192.npz"], cwd=repo,
                        capture_output=True, check=True).stdout
  assert data == head
  np.testing.assert_array_equal(_actions(shipped), before)
  new_sha = composition.checksum(shipped)
  assert new_sha != old_sha
  with open(results / "manifest.json") as f:
    manifest = json.load(f)
  assert manifest["controllers"]["walker"]["sha256"] == new_sha
  assert manifest["controllers"]["other"]["sha256"] == "f" * 64
  assert manifest["runs"][-1]["migrated"] == {"walker": {"from": old_sha, "to": new_sha}}
  # Only the snapshot the results name is left; metadata says where the rest are.
  assert os.listdir(os.path.join(shipped, "snapshots")) == ["64.npz"]
  with open(os.path.join(shipped, "metadata.json")) as f:
    info = json.load(f)
  commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True,
                          text=True, check=True).stdout.strip()
  assert info["snapshots"] == [64] and info["snapshots_in_history"] == {commit: [128, 192]}
  assert info["sha256"] == checkpoint.file_sha256(os.path.join(shipped, "checkpoint.npz"))
  # A run cannot go on from it, and says so; run again, the tool changes nothing.
  with pytest.raises(checkpoint.CheckpointError, match="policy alone"):
    trainer.train(toy_envs.PointMass, "point_mass", config, shipped, 256, seed=0, resume=True,
                  num_workers=0, eval_episodes=0, show_progress=False, log=lambda _: None)
  assert drop.main(["controllers/walker", "--results", "results"]) == 0
  assert composition.checksum(shipped) == new_sha


def test_bad_directories_are_refused(tmp_path, capsys):
  with pytest.raises(SystemExit) as stop:
    drop.main([str(tmp_path / "missing")])
  assert stop.value.code == 2 and "not a directory" in capsys.readouterr().err
