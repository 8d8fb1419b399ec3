"""The Adolph-lab staircase: its rules, convergence, rows on the fake world, resuming."""
import collections
import csv
import os

import numpy as np
import pytest

from protocols.trials import controllers, fake_world, procedures, staircase, tables
from protocols.analysis import psychometric
from protocols import run
from protocols.trials import executor

FAKE = "protocols.trials.fake_world:make_scene"
ZERO = controllers.resolve(["scripted:zero"])
GRID = np.linspace(0.0, 1.0, 101)


def _run(responder, budget=100, rules=staircase.Rules()):
  """A staircase against responder(difficulty) -> success, to its end."""
  stair = staircase.Staircase(rules, GRID, budget)
  while not stair.finished:
    stair.record(responder(GRID[stair.next_trial.level_index]))
  return stair


def _rows(path):
  with open(path, newline="") as f:
    return list(csv.DictReader(f))


def test_steps_are_levels_of_the_grid():
  assert staircase.Rules().level_steps(101) == (0, 2, 10)
  assert staircase.Rules().level_steps(11) == (0, 1, 1)
  with pytest.raises(ValueError, match="whole number of small steps"):
    staircase.Rules(large_step=0.05).level_steps(101)
  with pytest.raises(ValueError, match="at least 2 levels"):
    staircase.procedure("slopes", levels=1)
  with pytest.raises(ValueError, match="small_step"):
    staircase.Rules(small_step=0.2, large_step=0.1)


def test_the_sequence_follows_the_rules_by_hand():
  stair = _run(lambda d: d <= 0.33)
  # Baseline x2 at 0; up 0.1 per success; the first failure (0.4) steps back
  # 0.1, then steps are 0.02; every 5th trial after the baseline is a safe one
  # at 0; it stops when 0.32 has 3/3 and 0.34 0/3.
  assert [t.level_index for t in stair.history] == [0, 0, 10, 20, 30, 40, 0, 30, 32, 34, 32, 0,
                                                     34, 32, 34]
  assert [t.kind for t in stair.history].count("safe") == 2
  assert [t.trial_index for t in stair.history if t.level_index == 0] == [0, 1, 2, 3]
  assert stair.status == "met" and stair.threshold_level == 32
  assert stair.next_trial is None
  with pytest.raises(RuntimeError):
    stair.record(True)


@pytest.mark.parametrize("threshold, level", [(0.0, 0), (0.05, 4), (0.57, 56), (0.99, 98)])
def test_a_sharp_responder_gives_the_hardest_increment_it_passes(threshold, level):
  stair = _run(lambda d: d <= threshold + 1e-12)
  assert stair.status == "met" and stair.threshold_level == level


def test_a_noisy_responder_of_known_threshold_converges_to_it():
  truth = psychometric.Params(0.45, 0.05, 0.0)
  found = []
  for seed in range(20):
    rng = np.random.default_rng(seed)
    stair = _run(lambda d: rng.random() < truth.success(d), budget=staircase.DEFAULT_BUDGET)
    assert stair.status == "met"
    found.append(GRID[stair.threshold_level])
  # The rule's 67 % point; 1-up-1-down visits pull it a little towards 50 %.
  assert np.median(found) == pytest.approx(truth.difficulty_at(2 / 3), abs=0.03)
  assert np.percentile(found, 90) - np.percentile(found, 10) <= 0.1


def test_ceiling_floor_and_budget_end_a_staircase():
  always = _run(lambda d: True)
  assert always.status == "above_range" and max(t.level_index for t in always.history) == 100
  never = _run(lambda d: False)
  assert never.status == "below_range" and len(never.history) == 3  # 0/3 at the easiest
  short = _run(lambda d: d <= 0.5, budget=5)
  assert short.status == "budget_spent" and len(short.history) == 5


def test_restore_replays_recorded_outcomes_and_refuses_strays():
  procedure = staircase.procedure("gaps", trials=8)
  full = _run(lambda d: d <= 0.33, budget=8)
  outcomes = {(t.level_index, t.trial_index): t.success for t in full.history}
  restored = staircase.restore(procedure, outcomes)
  assert restored.history == full.history and restored.status == "budget_spent"
  # A larger budget goes on from there; a lower one still replays what is there.
  assert staircase.restore(staircase.procedure("gaps", trials=40), outcomes).next_trial == (
      staircase.Trial(32, 0, "staircase"))
  assert len(staircase.restore(staircase.procedure("gaps", trials=3), outcomes).history) == 8
  with pytest.raises(ValueError, match="not on this staircase's path"):
    staircase.restore(procedure, {**outcomes, (77, 0): True})


def test_staircase_trials_have_their_own_identity_and_seeds():
  stair, sweep = staircase.procedure("slopes"), procedures.get("slopes", levels=101)
  assert stair.name == "slopes_staircase" and stair.apparatus == "slope"
  assert stair.trial(0, 0).key != sweep.trial(0, 0).key
  assert stair.trial_seed(0, 0) != sweep.trial_seed(0, 0)
  assert stair.as_dict()["rules"]["min_trials"] == 3  # the manifest records the rules
  with pytest.raises(ValueError, match="unknown procedure"):
    staircase.procedure("stairs")


def test_a_staircase_on_the_fake_world_writes_valid_rows(tmp_path):
  out = str(tmp_path)
  stair = staircase.procedure("slopes")
  rows = staircase.run([stair], ZERO, out, backend=FAKE, progress=False)
  trials = _rows(os.path.join(out, "trials.csv"))
  assert len(rows) == len(trials) <= staircase.DEFAULT_BUDGET
  assert tuple(trials[0]) == tables.TRIAL_COLUMNS
  assert {r["procedure"] for r in trials} == {"slopes_staircase"}
  assert {r["levels"] for r in trials} == {"101"} and {r["natural_unit"] for r in trials} == {"deg"}
  keys = [tables.row_key(r) for r in trials]
  assert len(set(keys)) == len(keys)
  footfalls = collections.Counter(tables.row_key(r)
                                  for r in _rows(os.path.join(out, "footfalls.csv")))
  assert all(footfalls[tables.row_key(r)] == int(r["footfall_count"]) for r in trials)
  for r in trials:  # each row is its procedure's trial, seeded as such
    spec = stair.trial(int(r["level_index"]), int(r["trial_index"]))
    assert int(r["seed"]) == spec.seed and float(r["difficulty"]) == spec.difficulty
  # The stand-in falls on slopes steeper than 50 deg (d > 0.556): 0.54 is the
  # hardest increment of 0.02 it passes.
  (_, _, result), = staircase.restore_all([stair], ZERO, out)
  assert result.status == "met" and result.threshold_level == 54
  assert "met" in staircase.summary([stair], ZERO, out)


class _Interrupted(Exception):
  pass


def test_an_interrupted_staircase_resumes_without_repeating_trials(tmp_path, monkeypatch):
  stair = staircase.procedure("slopes")
  fresh = str(tmp_path / "fresh")
  staircase.run([stair], ZERO, fresh, backend=FAKE, progress=False)

  started = []

  def interrupting_scene(procedure, level_index, task_name="blind"):
    scene = fake_world.make_scene(procedure, level_index, task_name)
    begin = scene.begin

    def counting_begin(spec):
      started.append(spec.key)
      if len(started) == 7:
        raise _Interrupted()
      return begin(spec)

    scene.begin = counting_begin
    return scene

  out = str(tmp_path / "out")
  with monkeypatch.context() as patch:
    patch.setattr(executor.agents, "import_entry", lambda backend, *what: interrupting_scene)
    with pytest.raises(_Interrupted):
      staircase.run([stair], ZERO, out, backend="interrupting", progress=False)
  first = _rows(os.path.join(out, "trials.csv"))
  assert len(first) == 6
  staircase.run([stair], ZERO, out, backend=FAKE, progress=False)
  resumed = _rows(os.path.join(out, "trials.csv"))
  assert resumed[:6] == first  # nothing repeated or rewritten
  assert resumed == _rows(os.path.join(fresh, "trials.csv"))  # as if never interrupted
  before = open(os.path.join(out, "trials.csv")).read()
  staircase.run([stair], ZERO, out, backend=FAKE, progress=False)  # finished: runs nothing
  assert open(os.path.join(out, "trials.csv")).read() == before


def test_the_cli_runs_a_staircase_next_to_a_sweep(tmp_path, capsys):
  out = str(tmp_path)
  common = ["--controllers", "scripted:zero", "--backend", FAKE, "--out", out, "--no-figure",
            "--quiet"]
  assert run.main(["gaps", "--levels", "3", "--trials", "1", "--workers", "1"] + common) == 0
  assert run.main(["gaps", "--procedure", "staircase", "--trials", "6"] + common) == 0
  printed = capsys.readouterr().out
  assert "gaps_staircase" in printed and "scripted:zero" in printed
  trials = _rows(os.path.join(out, "trials.csv"))
  by_procedure = collections.Counter(r["procedure"] for r in trials)
  assert by_procedure["gaps"] == 3 and 1 <= by_procedure["gaps_staircase"] <= 6
  with pytest.raises(SystemExit) as exit_info:
    run.main(["gaps", "--procedure", "staircase", "--levels", "1"] + common)
  assert exit_info.value.code == 2
  assert "at least 2 levels" in capsys.readouterr().err


def test_a_staircase_refuses_a_directory_another_run_writes(tmp_path):
  out = str(tmp_path)
  with tables.exclusive(out):
    with pytest.raises(ValueError, match="another run is writing"):
      staircase.run([staircase.procedure("slopes")], ZERO, out, backend=FAKE, progress=False)
  assert not os.path.exists(os.path.join(out, "trials.csv"))
