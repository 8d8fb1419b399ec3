"""The manifest: contents, merging across runs, refusing mixed results."""
import json

import pytest

from protocols import controllers, manifest, procedures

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
