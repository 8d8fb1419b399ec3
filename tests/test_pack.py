"""footfalls.csv packed one file per controller and unpacked back, losing nothing."""
import csv
import os
import shutil

import pytest

from protocols.trials import controllers, procedures
from protocols.storage import pack, retire
from protocols.trials import sweep

FAKE = "protocols.trials.fake_world:make_scene"
ZERO = controllers.ControllerRef("zero", "scripted:zero", "a" * 64)
OTHER = controllers.ControllerRef("lab:other", "scripted:zero", "b" * 64)
STUDY = [procedures.get("gaps", levels=2, trials=2)]


def _results(out):
  sweep.run(STUDY, [ZERO, OTHER], out, workers=1, backend=FAKE, progress=False)
  with open(os.path.join(out, "footfalls.csv"), newline="") as f:
    return list(csv.DictReader(f))


def _bytes(path):
  with open(path, "rb") as f:
    return f.read()


def test_pack_writes_one_reproducible_part_per_controller_and_unpack_restores_rows(tmp_path):
  out = str(tmp_path / "results")
  rows = _results(out)
  original = _bytes(os.path.join(out, "footfalls.csv"))
  counts = pack.pack(out)
  assert counts == {"zero": sum(r["controller"] == "zero" for r in rows),
                    "lab:other": sum(r["controller"] == "lab:other" for r in rows)}
  assert min(counts.values()) > 0
  parts = os.path.join(out, "footfalls")
  assert sorted(os.listdir(parts)) == ["lab_other.csv.gz", "zero.csv.gz"]
  assert _bytes(os.path.join(out, "footfalls.csv")) == original  # only read
  first = _bytes(os.path.join(parts, "zero.csv.gz"))
  pack.pack(out)
  assert _bytes(os.path.join(parts, "zero.csv.gz")) == first  # no time, no name inside

  # A fresh checkout has trials.csv and the parts: unpacking gives every row back.
  clone = str(tmp_path / "clone")
  shutil.copytree(parts, os.path.join(clone, "footfalls"))
  shutil.copy(os.path.join(out, "trials.csv"), clone)
  assert pack.unpack(clone) == len(rows)
  with open(os.path.join(clone, "footfalls.csv"), newline="") as f:
    restored = list(csv.DictReader(f))
  key = lambda r: tuple(sorted(r.items()))
  assert sorted(restored, key=key) == sorted(rows, key=key)
  assert pack.unpack(clone) == 0  # already there: nothing written


def test_unpack_refuses_to_overwrite_other_rows_and_pack_drops_retired_parts(tmp_path):
  out = str(tmp_path)
  _results(out)
  pack.pack(out)
  table = os.path.join(out, "footfalls.csv")
  with open(table) as f:
    lines = f.readlines()
  with open(table, "w") as f:
    f.writelines(lines[:-1])  # one row fewer than the parts
  kept = _bytes(table)
  with pytest.raises(ValueError, match="other rows"):
    pack.unpack(out)
  assert _bytes(table) == kept

  # A retired controller's part goes: its rows are in the archive now.
  with open(table, "w") as f:
    f.writelines(lines)
  retire.retire(out, "zero")
  assert set(pack.pack(out)) == {"lab:other"}
  assert os.listdir(os.path.join(out, "footfalls")) == ["lab_other.csv.gz"]


def test_pack_refuses_a_torn_table_and_a_directory_without_one(tmp_path):
  with pytest.raises(ValueError, match="no footfalls.csv"):
    pack.pack(str(tmp_path))
  with pytest.raises(ValueError, match="no footfalls/"):
    pack.unpack(str(tmp_path))
  _results(str(tmp_path))
  with open(os.path.join(tmp_path, "footfalls.csv"), "a") as f:
    f.write("gaps,gap,2\n")
  with pytest.raises(ValueError, match="torn line"):
    pack.pack(str(tmp_path))
  assert not os.path.exists(os.path.join(tmp_path, "footfalls"))


def test_a_run_into_a_packed_directory_waits_for_unpack_and_pack_refuses_a_partial_table(
    tmp_path):
  out = str(tmp_path)
  rows = _results(out)
  pack.pack(out)
  parts = {name: _bytes(os.path.join(out, "footfalls", name))
           for name in os.listdir(os.path.join(out, "footfalls"))}
  os.remove(os.path.join(out, "footfalls.csv"))  # a fresh checkout: the parts only
  with pytest.raises(ValueError, match="--unpack"):
    sweep.run(STUDY, [ZERO, OTHER], out, workers=1, backend=FAKE, progress=False)
  # A table holding only some trials' footfalls is refused, the parts kept.
  with open(os.path.join(out, "footfalls.csv"), "w", newline="") as f:
    writer = csv.DictWriter(f, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows[:3])
  with pytest.raises(ValueError, match="does not match trials.csv"):
    pack.pack(out)
  assert {name: _bytes(os.path.join(out, "footfalls", name)) for name in parts} == parts


def _packed_clone(tmp_path):
  """A fresh checkout of a packed directory: trials.csv and the parts, no footfalls.csv."""
  out = str(tmp_path / "results")
  _results(out)
  pack.pack(out)
  clone = str(tmp_path / "clone")
  shutil.copytree(os.path.join(out, "footfalls"), os.path.join(clone, "footfalls"))
  shutil.copy(os.path.join(out, "trials.csv"), clone)
  return clone


def _unpack_fails(clone, capsys, message):
  with pytest.raises(SystemExit) as exit_info:
    pack.main([clone, "--unpack"])
  assert exit_info.value.code == 2
  err = capsys.readouterr().err
  assert message in err and "Traceback" not in err, err
  assert sorted(os.listdir(clone)) == ["footfalls", "trials.csv"]  # nothing written


def test_a_truncated_or_bit_flipped_part_is_a_clear_error_and_nothing_is_written(
    tmp_path, capsys):
  clone = _packed_clone(tmp_path)
  part = os.path.join(clone, "footfalls", "zero.csv.gz")
  good = _bytes(part)
  with open(part, "wb") as f:
    f.write(good[:len(good) // 2])
  _unpack_fails(clone, capsys, "zero.csv.gz is damaged")
  flipped = bytearray(good)
  flipped[len(good) // 2] ^= 0x10
  with open(part, "wb") as f:
    f.write(bytes(flipped))
  _unpack_fails(clone, capsys, "zero.csv.gz is damaged")


def test_unpack_with_a_part_missing_is_refused_against_trials_csv(tmp_path, capsys):
  clone = _packed_clone(tmp_path)
  os.remove(os.path.join(clone, "footfalls", "lab_other.csv.gz"))
  _unpack_fails(clone, capsys, "lab:other")
  with pytest.raises(ValueError, match="does not match trials.csv"):
    pack.unpack(clone)


def _trial_rows(path):
  with open(path, newline="") as f:
    return list(csv.DictReader(f))


def _parts_only_checkout(tmp_path):
  """A packed directory as git checks it out: the manifest and both tables'
  parts, neither table (both are ignored where a directory is packed)."""
  out = str(tmp_path / "results")
  _results(out)
  pack.pack(out)
  clone = str(tmp_path / "clone")
  for folder in ("trials", "footfalls"):
    shutil.copytree(os.path.join(out, folder), os.path.join(clone, folder))
  shutil.copy(os.path.join(out, "manifest.json"), clone)
  return out, clone


def test_trials_csv_is_packed_per_controller_and_a_reader_rebuilds_it(tmp_path):
  out, clone = _parts_only_checkout(tmp_path)
  trials = _trial_rows(os.path.join(out, "trials.csv"))
  parts = os.path.join(out, "trials")
  assert sorted(os.listdir(parts)) == ["lab_other.csv.gz", "zero.csv.gz"]
  first = _bytes(os.path.join(parts, "zero.csv.gz"))
  pack.pack(out)
  assert _bytes(os.path.join(parts, "zero.csv.gz")) == first  # reproducible
  # A reader of the checkout gets the whole table, every row once.
  path = pack.trials_table(clone)
  key = lambda r: tuple(sorted(r.items()))
  assert sorted(_trial_rows(path), key=key) == sorted(trials, key=key)
  assert len(trials) == 2 * 2 * 2  # 2 controllers x 2 levels x 2 trials
  assert pack.trials_table(clone) == path  # current: used as it is
  # A run into it waits for the unpack, which then rebuilds footfalls.csv too.
  os.remove(path)
  with pytest.raises(ValueError, match="trials.csv is packed in trials/; .*--unpack"):
    sweep.run(STUDY, [ZERO, OTHER], clone, workers=1, backend=FAKE, progress=False)
  assert pack.unpack(clone) > 0
  assert sorted(_trial_rows(path), key=key) == sorted(trials, key=key)
  assert sorted(os.listdir(clone)) == ["footfalls", "footfalls.csv", "manifest.json", "trials",
                                       "trials.csv"]


def test_a_trials_csv_older_than_changed_parts_is_refused_not_read(tmp_path):
  _, clone = _parts_only_checkout(tmp_path)
  path = pack.trials_table(clone)
  kept = _bytes(path)
  # A pull brings a part with other rows (here: one trial fewer), newer than the table.
  part = os.path.join(clone, "trials", "zero.csv.gz")
  rows = pack.read_parts(clone, pack.TRIALS)
  zero = [r for r in rows if r[pack.TRIALS[1].index("controller")] == "zero"]
  pack._write_part(part, zero[:-1], pack.TRIALS)  # pylint: disable=protected-access
  later = os.path.getmtime(path) + 5
  os.utime(part, (later, later))
  with pytest.raises(ValueError, match="other rows than trials/"):
    pack.trials_table(clone)
  assert _bytes(path) == kept  # nothing overwritten
  os.remove(path)
  assert len(_trial_rows(pack.trials_table(clone))) == len(rows) - 1


def test_pack_refuses_a_trials_csv_without_a_controller_of_the_manifest(tmp_path):
  out = str(tmp_path)
  _results(out)
  pack.pack(out)
  parts = {name: _bytes(os.path.join(out, "trials", name))
           for name in os.listdir(os.path.join(out, "trials"))}
  # A run's table started afresh beside the parts holds only one controller.
  for name in ("trials.csv", "footfalls.csv"):
    path = os.path.join(out, name)
    with open(path, newline="") as f:
      lines = [l for l in f if ",lab:other," not in l]
    with open(path, "w", newline="") as f:
      f.writelines(lines)
  with pytest.raises(ValueError, match="no rows of lab:other"):
    pack.pack(out)
  assert {name: _bytes(os.path.join(out, "trials", name)) for name in parts} == parts


def test_a_reader_cli_reads_a_packed_checkout(tmp_path, capsys):
  from protocols.analysis import adjustment  # pylint: disable=import-outside-toplevel
  _, clone = _parts_only_checkout(tmp_path)
  assert adjustment.main([clone, "--base", "zero"]) in (0, None)
  assert os.path.exists(os.path.join(clone, "trials.csv"))
  assert "Traceback" not in capsys.readouterr().err
