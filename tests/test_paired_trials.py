"""tools/paired_trials.py: the same trials, two controllers, McNemar's exact test."""
import importlib.util
import pathlib

import pytest

from protocols.trials import controllers, procedures
from protocols.trials import sweep

SPEC = importlib.util.spec_from_file_location(
    "paired_trials", pathlib.Path(__file__).parent.parent / "tools" / "paired_trials.py")
paired_trials = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(paired_trials)


def _row(level, trial, outcome, seed=None, reason=None):
  return dict(levels=21, level_index=level, trial_index=trial, outcome=outcome,
              seed=seed if seed is not None else 100 * level + trial, natural_value=0.1 * level,
              end_reason=reason or ("crossed" if outcome == "success" else "pelvis_low"),
              approach_speed=0.8, speed_on_obstacle=1.0, last_step_placement=-0.05,
              step_length_1=0.3)


def _side(outcomes):
  return {(21, level, trial): _row(level, trial, o) for (level, trial), o in outcomes.items()}


def test_discordant_pairs_and_the_exact_mcnemar_p():
  a = _side({(0, t): "success" for t in range(10)})
  b = _side({(0, t): "success" if t < 2 else "fall" for t in range(10)})
  paired = paired_trials.pairs(a, b)
  assert paired_trials.counts(paired) == (10, 10, 2, 8, 0)
  assert paired_trials.mcnemar(8, 0) == pytest.approx(2 * 0.5 ** 8)
  assert paired_trials.mcnemar(3, 3) == pytest.approx(1.0)
  assert paired_trials.mcnemar(0, 0) == 1.0
  text = paired_trials.report(paired, "a", "b")
  assert "B failures: pelvis_low 8" in text and "A failures: none" in text


def test_only_shared_trials_at_the_chosen_levels_pair_and_seeds_must_agree():
  a = _side({(0, 0): "success", (1, 0): "fall", (2, 0): "success"})
  b = _side({(1, 0): "success", (2, 0): "success", (3, 0): "fall"})
  assert [p[0]["level_index"] for p in paired_trials.pairs(a, b)] == [1, 2]
  assert [p[0]["level_index"] for p in paired_trials.pairs(a, b, range(2, 4))] == [2]
  assert paired_trials.parse_levels("10:13,14") == {10, 11, 12, 14}
  with pytest.raises(ValueError, match="share no trials"):
    paired_trials.pairs(a, b, range(5, 6))
  b[(21, 1, 0)] = _row(1, 0, "success", seed=7)
  with pytest.raises(ValueError, match="not the same trial"):
    paired_trials.pairs(a, b)


def test_the_command_pairs_a_results_directory_with_another(tmp_path, capsys):
  gaps = procedures.get("gaps", levels=2, trials=2)
  for directory in ("one", "two"):
    sweep.run([gaps], controllers.resolve(["scripted:zero"]), str(tmp_path / directory), 1,
              "protocols.trials.fake_world:make_scene", progress=False)
  assert paired_trials.main([str(tmp_path / "one"), "gaps", "scripted:zero",
                             f"{tmp_path / 'two'}:scripted:zero"]) == 0
  out = capsys.readouterr().out
  (pooled,) = [line.split() for line in out.splitlines() if line.split()[:1] == ["all"]]
  assert pooled[1] == "4" and pooled[4:6] == ["0", "0"]  # the same controller: concordant
  with pytest.raises(SystemExit) as exit_info:
    paired_trials.main([str(tmp_path / "one"), "slopes", "scripted:zero", "scripted:zero"])
  assert exit_info.value.code == 2
