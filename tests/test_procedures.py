"""Procedures as data and each trial's deterministic seed."""
import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

from protocols.trials import procedures


def test_the_study_procedures():
  assert set(procedures.PROCEDURES) == {"slopes", "dropoffs", "gaps", "bridges"}
  for name, procedure in procedures.PROCEDURES.items():
    assert procedure.num_trials == 5050
    assert procedure.command == (0.8, 0.0, 0.0)
    assert procedure.apparatus == procedures.APPARATUS[name]
  np.testing.assert_allclose(procedures.PROCEDURES["gaps"].difficulties, np.arange(101) / 100)


def test_quick_size_and_overrides():
  quick = procedures.get("slopes")
  assert (quick.num_levels, quick.trials_per_level) == (11, 5)
  np.testing.assert_allclose(quick.difficulties, np.arange(11) / 10)
  assert procedures.get("gaps", "full").num_trials == 5050
  study = procedures.get("gaps", "study")
  assert study.num_trials == 420
  np.testing.assert_allclose(study.difficulties, np.arange(21) / 20)
  assert procedures.get("gaps", levels=3, trials=2).num_trials == 6
  with pytest.raises(ValueError):
    procedures.get("stairs")
  with pytest.raises(ValueError):
    procedures.get("gaps", size="huge")


def test_procedures_are_frozen():
  with pytest.raises(dataclasses.FrozenInstanceError):
    procedures.PROCEDURES["gaps"].num_levels = 3


def test_start_pose_is_drawn_within_the_study_ranges_and_replays():
  procedure = procedures.PROCEDURES["bridges"]
  specs = procedure.level_trials(37)
  starts = np.array([s.start_distance for s in specs])
  lateral = np.array([s.lateral_offset for s in specs])
  assert starts.min() >= 3.0 and starts.max() <= 3.5
  assert lateral.min() >= 0.0 and lateral.max() <= 0.25
  assert specs[4] == procedure.trial(37, 4)
  assert specs[4].difficulty == pytest.approx(0.37)
  with pytest.raises(IndexError):
    procedure.trial(101, 0)


def test_seeds_differ_between_trials_levels_and_procedures():
  slopes = procedures.PROCEDURES["slopes"]
  seeds = {slopes.trial_seed(l, t) for l in range(101) for t in range(50)}
  assert len(seeds) == 5050
  assert slopes.trial_seed(3, 4) != procedures.PROCEDURES["gaps"].trial_seed(3, 4)
  assert procedures.get("slopes").trial_seed(1, 0) != slopes.trial_seed(1, 0)


# Pinned so that a change to how seeds are derived cannot slip through.
GOLDEN = "import protocols.trials.procedures as p; print(p.PROCEDURES['gaps'].trial_seed(40, 7))"


def test_seeds_are_stable_across_processes_and_hash_seeds():
  here = procedures.PROCEDURES["gaps"].trial_seed(40, 7)
  root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
  for hash_seed in ("1", "2"):
    env = dict(os.environ, PYTHONHASHSEED=hash_seed, PYTHONPATH=root)
    out = subprocess.run([sys.executable, "-c", GOLDEN], env=env, capture_output=True,
                         text=True, check=True)
    assert int(out.stdout) == here


def test_a_replication_seed_draws_other_trials_and_zero_is_the_studys():
  slopes = procedures.PROCEDURES["slopes"]
  # Pinned: the default's seeds are the ones every committed result was written with.
  assert slopes.trial_seed(3, 4) == 281650628
  assert procedures.get("gaps").trial_seed(0, 0) == 4158531937
  assert dataclasses.replace(slopes, replication_seed=0) == slopes
  default = {slopes.trial_seed(l, t) for l in range(101) for t in range(50)}
  for seed in (1, 2):
    replication = dataclasses.replace(slopes, replication_seed=seed)
    drawn = {replication.trial_seed(l, t) for l in range(101) for t in range(50)}
    assert len(drawn) == 5050 and not drawn & default
    assert replication.trial(3, 4).seed == replication.trial_seed(3, 4)
    assert replication.as_dict()["replication_seed"] == seed
  assert "replication_seed" not in slopes.as_dict()  # the manifest entry as before
  with pytest.raises(ValueError, match="replication seed"):
    dataclasses.replace(slopes, replication_seed=-1)
