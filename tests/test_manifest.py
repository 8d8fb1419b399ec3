"""The manifest: contents, merging across runs, refusing mixed results."""
import dataclasses
import json
import os

import pytest

from protocols.trials import controllers, manifest, outcomes, procedures

ZERO = controllers.resolve(["scripted:zero"])


def test_manifest_holds_procedures_criteria_versions_and_checksums(tmp_path):
  path = str(tmp_path / "manifest.json")
  written = manifest.update(path, manifest.build([procedures.get("gaps")], ZERO, "b", ["x"]))
  with open(path) as f:
    assert json.load(f) == written
  gaps = written["procedures"]["gaps@11"]
  assert gaps["criteria"]["success_distance"] == 1.0
  assert gaps["thresholds"] == {"touchdown": 50.0, "liftoff": 20.0}
  assert written["controllers"]["scripted:zero"]["sha256"] == ZERO[0].sha256
  assert written["runs"][0]["versions"]["numpy"]
  assert "pelvis_low" in written["definitions"]["outcomes"]["order"]


def test_runs_merge_and_more_trials_per_level_are_allowed(tmp_path):
  path = str(tmp_path / "manifest.json")
  manifest.update(path, manifest.build([procedures.get("gaps")], ZERO, "b"))
  more = procedures.get("gaps", trials=9)
  merged = manifest.update(path, manifest.build([more, procedures.get("slopes")], ZERO, "b"))
  assert len(merged["runs"]) == 2
  assert merged["procedures"]["gaps@11"]["trials_per_level"] == 9
  assert set(merged["procedures"]) == {"gaps@11", "slopes@11"}


def test_a_changed_controller_or_procedure_is_refused(tmp_path):
  path = str(tmp_path / "manifest.json")
  manifest.update(path, manifest.build([procedures.get("gaps")], ZERO, "b"))
  changed = [controllers.ControllerRef("scripted:zero", "elsewhere", "0" * 64)]
  with pytest.raises(ValueError, match="changed"):
    manifest.update(path, manifest.build([procedures.get("gaps")], changed, "b"))
  other = procedures.get("gaps").__class__(
      **dict(procedures.get("gaps").__dict__, time_limit=3.0))
  with pytest.raises(ValueError, match="differs"):
    manifest.update(path, manifest.build([other], ZERO, "b"))


def test_an_entry_written_before_the_refusal_criteria_merges_and_gains_them(tmp_path):
  path = str(tmp_path / "manifest.json")
  manifest.update(path, manifest.build([procedures.get("gaps")], ZERO, "b"))
  with open(path) as f:
    old = json.load(f)
  for name in outcomes.ADDED_CRITERIA:  # as the study's entries were written
    del old["procedures"]["gaps@11"]["criteria"][name]
  with open(path, "w") as f:
    json.dump(old, f)
  merged = manifest.update(path, manifest.build([procedures.get("gaps")], ZERO, "b"))
  assert merged["procedures"]["gaps@11"]["criteria"]["still_time"] == 2.0
  # Other refusal criteria than the defaults are another procedure.
  other = dataclasses.replace(procedures.get("gaps"),
                              criteria=outcomes.Criteria(still_time=5.0))
  with pytest.raises(ValueError, match="differs"):
    manifest.update(path, manifest.build([other], ZERO, "b"))


@pytest.mark.shipped
def test_the_study_manifest_still_takes_this_codes_procedures():
  # study/ was written before refusals: a run adding rows to it must merge.
  root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
  study = manifest.read(os.path.join(root, "study", "manifest.json"))
  now = [procedures.get(name, "study") for name in procedures.NAMES]
  merged = manifest.merge(study, manifest.build(now, ZERO, "b"), with_rows=set())
  assert merged["procedures"]["gaps@21"]["criteria"]["still_speed"] == 0.1
