"""Pins of the committed study results (marked `shipped`): `study/` must
describe the controllers as shipped, whole, with every trial once.

A reshipped controller whose old rows were not retired and rerun fails
here, before a reader takes its old rows for the new network's.
"""
import collections
import csv
import json
import os
import subprocess

import pytest

from protocols.trials import controllers, manifest, tables
from protocols.storage import pack, retire

pytestmark = pytest.mark.shipped

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STUDY = os.path.join(ROOT, "study")


def _manifest():
  with open(os.path.join(STUDY, "manifest.json")) as f:
    return json.load(f)


def test_every_controller_in_the_study_is_the_one_shipped():
  for name, ref in _manifest()["controllers"].items():
    directory = os.path.join(ROOT, ref["source"])
    assert os.path.isdir(directory), f"{name}: {ref['source']} is not shipped"
    assert controllers.checksum(directory) == ref["sha256"], (
        f"{name} was reshipped after its study rows were written: "
        f"python -m protocols.retire {name} --out study, then rerun it")


def test_each_controller_has_every_study_trial_of_each_procedure_once():
  procedures = _manifest()["procedures"]
  with open(pack.trials_table(STUDY), newline="") as f:
    rows = list(csv.DictReader(f))
  keys = collections.Counter(tables.row_key(r) for r in rows)
  assert max(keys.values()) == 1
  per = collections.Counter((r["controller"], f"{r['procedure']}@{r['levels']}") for r in rows)
  names = set(_manifest()["controllers"])
  assert {c for c, _ in per} == names
  for name in names:
    for key, procedure in procedures.items():
      expected = procedure["num_levels"] * procedure["trials_per_level"]
      assert per[(name, key)] == expected, (name, key)


def _shallow():
  done = subprocess.run(("git", "rev-parse", "--is-shallow-repository"), cwd=ROOT,
                        capture_output=True, text=True, check=False)
  return done.returncode != 0 or done.stdout.strip() != "false"


@pytest.mark.parametrize("directory", ["study", "study/staircase",
                                       "controllers/visual_multi/trajectory"])
def test_retired_rows_are_in_history_whole_and_not_copied_in_the_tree(directory):
  out = os.path.join(ROOT, directory)
  with open(os.path.join(out, "manifest.json")) as f:
    retired = json.load(f).get("retired", [])
  assert retired and not os.path.exists(os.path.join(out, "retired"))
  if _shallow():
    pytest.skip("retired rows are read from git history, which a shallow clone lacks")
  for entry in retired:
    trials, footfalls = retire.retired_rows(out, entry)  # checks the counts
    assert {r["controller"] for r in trials} == {entry["name"]}
    assert len(footfalls) == entry["footfalls"] > 0
  assert manifest.FORMAT == _manifest()["format"]


def test_footfall_parts_hold_each_trials_footfalls_and_no_others():
  wrong, orphans = pack.mismatches(STUDY, pack.read_parts(STUDY))
  assert not orphans, f"footfalls of trials not in trials.csv, e.g. {orphans[0]}"
  assert not wrong, (f"{len(wrong)} trials' footfalls differ from footfall_count, e.g. "
                     f"{wrong[0]}: python -m protocols.pack study")


def test_the_study_trials_have_the_default_seeds():
  # A replication seed (protocols.run --seed N) must leave the default, 0, the study's.
  from protocols.watching import replay  # pylint: disable=import-outside-toplevel
  entries = _manifest()["procedures"]
  assert _manifest().get("seed", 0) == 0
  with open(pack.trials_table(STUDY), newline="") as f:
    rows = list(csv.DictReader(f))
  built = {key: replay.procedure_from_manifest(entry) for key, entry in entries.items()}
  seeds = {}
  for row in rows:
    procedure = built[f"{row['procedure']}@{row['levels']}"]
    key = (procedure.name, int(row["level_index"]), int(row["trial_index"]))
    if key not in seeds:
      seeds[key] = procedure.trial_seed(key[1], key[2])
    assert int(row["seed"]) == seeds[key], row
