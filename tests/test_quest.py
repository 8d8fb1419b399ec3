"""QUEST+ (protocols.trials.quest): our function, known thresholds recovered, resuming, errors."""
import collections
import csv
import os
import sys

import numpy as np
import pytest

pytest.importorskip("questplus")

# pylint: disable=wrong-import-position
from protocols.analysis import analyze, psychometric
from protocols.trials import controllers, fake_world, procedures, quest, staircase
from protocols import run

FAKE = "protocols.trials.fake_world:make_scene"
ZERO = controllers.resolve(["scripted:zero"])
GRID = np.linspace(0.0, 1.0, quest.GRID_LEVELS)
TWO_THIRDS = 2.0 / 3.0


def _run(responder, budget=quest.DEFAULT_BUDGET):
  """QUEST+ against responder(difficulty) -> success, to its budget."""
  q = quest.Quest(GRID, budget)
  while not q.finished:
    q.record(responder(GRID[q.next_trial.level_index]))
  return q


def _at(estimate, criterion):
  return next(t for t in estimate.thresholds if t.criterion == criterion)


def _rows(path):
  with open(path, newline="") as f:
    return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def sharp():
  """A responder that succeeds up to d = 0.43 and fails beyond (a step)."""
  return _run(lambda d: d <= 0.43 + 1e-12)


def test_questplus_likelihood_is_our_affordance_function():
  qp = quest.make_questplus(GRID)
  success = qp.likelihoods.sel(response="success", lapse_rate=0.0)
  for m, w, lapse in [(0.3, 0.07, 0.0), (-0.5, 1.0, 0.2), (1.2, 0.16, 0.05)]:
    point = success.sel(mean=m, sd=w, lower_asymptote=lapse, method="nearest")
    params = psychometric.Params(float(point["mean"]), float(point["sd"]),
                                 float(point["lower_asymptote"]))
    np.testing.assert_allclose(point.values, params.success(GRID), atol=1e-12)


def test_a_sharp_responder_is_bracketed_to_a_level(sharp):
  # A step: every criterion's threshold is the step. The posterior mean lies
  # within two levels of it (the step lies between 0.43 and 0.44, and the
  # width domain's narrowest value, one level, still spreads it a little).
  for criterion in psychometric.CRITERIA:
    found = _at(sharp.estimate(), criterion)
    assert found.status == "ok" and found.difficulty == pytest.approx(0.435, abs=0.02)
    assert found.lo <= found.difficulty <= found.hi and found.hi - found.lo <= 0.06
  assert len(sharp.history) == quest.DEFAULT_BUDGET


def test_a_noisy_responder_of_known_threshold_is_recovered_in_40_trials():
  # The study's gaps functions: midpoint 0.27..0.34, width 0.07..0.13.
  truth = psychometric.Params(0.34, 0.11, 0.0)
  true_67 = truth.difficulty_at(TWO_THIRDS)  # 0.293
  rng = np.random.default_rng(0)
  found = _at(_run(lambda d: rng.random() < truth.success(d)).estimate(), TWO_THIRDS)
  # Tolerance 0.06 of difficulty (6 levels, 6 cm of gap): in 10 seeded runs
  # of 40 trials on this function the error's RMS was 0.035 and its largest
  # 0.051 (their credible intervals, median width 0.16, all held the truth).
  # The sweep's own 95 % interval on such functions is about +-0.025 with
  # 420 trials; 40 trials cannot do better than about 3x that.
  assert found.status == "ok" and found.difficulty == pytest.approx(true_67, abs=0.06)
  assert found.lo <= true_67 <= found.hi  # the credible interval holds the truth


def test_a_replay_of_a_prefix_takes_the_same_path_and_names_the_next_trial(sharp):
  # QUEST+'s choice is deterministic (argmin of expected entropy), so a
  # replay of recorded outcomes retraces the run and the first trial it does
  # not find is the next one.
  procedure = quest.procedure("gaps")
  outcomes = {(t.level_index, t.trial_index): t.success for t in sharp.history}
  prefix = dict(list(outcomes.items())[:12])
  restored = quest.restore(procedure, prefix)
  assert restored.history == sharp.history[:12]
  following = sharp.history[12]
  assert restored.next_trial == quest.Trial(following.level_index, following.trial_index)
  with pytest.raises(ValueError, match="not on QUEST"):
    quest.restore(procedure, {**dict(list(outcomes.items())[:3]), (99, 3): True})


def test_quest_trials_have_their_own_identity_and_seeds():
  q, sweep = quest.procedure("slopes"), procedures.get("slopes", levels=101)
  stair = staircase.procedure("slopes")
  assert q.name == "slopes_quest" and q.apparatus == "slope" and q.budget == 40
  assert quest.is_quest(q.name) and not staircase.is_staircase(q.name)
  assert len({p.trial(3, 0).key for p in (q, sweep, stair)}) == 3
  assert len({p.trial_seed(3, 0) for p in (q, sweep, stair)}) == 3
  assert q.as_dict()["domain"]["lapses"] == (0.0, 0.05, 0.2)  # in the manifest


def test_bad_input_is_refused():
  with pytest.raises(ValueError, match="unknown procedure"):
    quest.procedure("stairs")
  with pytest.raises(ValueError, match="at least 2 levels"):
    quest.procedure("slopes", levels=1)
  with pytest.raises(ValueError, match="lapses"):
    quest.Domain(lapses=(0.1, 0.0), lapse_prior=(1.0, 1.0))
  with pytest.raises(ValueError, match="one positive weight"):
    quest.Domain(lapse_prior=(1.0,))
  with pytest.raises(ValueError, match="width domain"):
    quest.Domain(width_lo=0.0)
  with pytest.raises(ValueError, match="not a QUEST"):
    quest.run([staircase.procedure("slopes")], ZERO, "unused", backend=FAKE, progress=False)
  with pytest.raises(ValueError, match="no trials"):
    quest.analyse([], [])


def test_the_cli_without_questplus_says_how_to_install(tmp_path, monkeypatch, capsys):
  monkeypatch.setitem(sys.modules, "questplus", None)  # makes `import questplus` fail
  out = str(tmp_path / "out")
  with pytest.raises(SystemExit) as exit_info:
    run.main(["slopes", "--procedure", "quest", "--controllers", "scripted:zero",
              "--backend", FAKE, "--out", out, "--quiet", "--no-figure"])
  assert exit_info.value.code == 2
  err = capsys.readouterr().err
  assert 'pip install -e ".[quest]"' in err and "Traceback" not in err
  assert not os.path.exists(out)


class _Interrupted(Exception):
  pass


def test_an_interrupted_quest_resumes_and_analyze_reports_it(tmp_path, monkeypatch):
  q = quest.procedure("slopes", trials=8)
  fresh = str(tmp_path / "fresh")
  rows = quest.run([q], ZERO, fresh, backend=FAKE, progress=False)
  assert len(rows) == 8 and {r["procedure"] for r in rows} == {"slopes_quest"}
  for r in rows:  # each row is its procedure's trial, seeded as such
    assert r["seed"] == q.trial(r["level_index"], r["trial_index"]).seed

  started = []
  begin = fake_world.FakeScene.begin

  def counting_begin(scene, spec):  # the 5th trial is interrupted
    started.append(spec.key)
    if len(started) == 5:
      raise _Interrupted()
    return begin(scene, spec)

  out = str(tmp_path / "out")
  with monkeypatch.context() as patch:
    patch.setattr(fake_world.FakeScene, "begin", counting_begin)
    with pytest.raises(_Interrupted):
      quest.run([q], ZERO, out, backend=FAKE, progress=False)
  first = _rows(os.path.join(out, "trials.csv"))
  assert len(first) == 4
  quest.run([q], ZERO, out, backend=FAKE, progress=False)
  resumed = _rows(os.path.join(out, "trials.csv"))
  assert resumed[:4] == first and resumed == _rows(os.path.join(fresh, "trials.csv"))

  _, _, table = analyze.analyse_directory(fresh, bootstrap=20)
  mine = {round(r["criterion"], 2): r for r in table if r["method"] == "quest"}
  assert set(mine) == {0.5, 0.67}
  for r in mine.values():  # the stand-in falls on slopes steeper than 50 deg (d > 0.556)
    assert r["procedure"] == "slopes_quest" and r["trials"] == 8
    assert r["status"] == "ok" and r["difficulty_lo"] <= r["difficulty"] <= r["difficulty_hi"]
    assert r["difficulty"] == pytest.approx(0.556, abs=0.1) and r["natural_unit"] == "deg"


def test_the_cli_runs_quest_next_to_a_sweep(tmp_path, capsys):
  out = str(tmp_path)
  common = ["--controllers", "scripted:zero", "--backend", FAKE, "--out", out, "--no-figure",
            "--quiet"]
  assert run.main(["gaps", "--levels", "3", "--trials", "1", "--workers", "1"] + common) == 0
  assert run.main(["gaps", "--procedure", "quest", "--trials", "5"] + common) == 0
  printed = capsys.readouterr().out
  assert "gaps_quest" in printed and "67 %" in printed
  by_procedure = collections.Counter(r["procedure"]
                                     for r in _rows(os.path.join(out, "trials.csv")))
  assert by_procedure == {"gaps": 3, "gaps_quest": 5}
  with pytest.raises(SystemExit) as exit_info:
    run.main(["gaps", "--procedure", "quest", "--executor", "ray"] + common)
  assert exit_info.value.code == 2
  assert "no executor but the local one" in capsys.readouterr().err
