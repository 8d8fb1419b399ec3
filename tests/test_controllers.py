"""Naming, checksumming and loading controllers."""
import numpy as np
import pytest

from protocols import controllers


def test_scripted_zero_controller():
  (ref,) = controllers.resolve(["scripted:zero"])
  controller = controllers.load(ref)
  controller.reset()
  np.testing.assert_array_equal(controller.act(None), np.zeros(10))
  assert controllers.task_name(controller) == "blind"


def test_the_task_comes_from_the_checkpoint_metadata():
  trained = type("Trained", (), {"metadata": {"task": "visual_combined"}})()
  assert controllers.task_name(trained) == "visual_combined"


def test_directories_are_named_and_checksummed_by_content(tmp_path):
  for name in ("a", "b"):
    (tmp_path / name).mkdir()
    (tmp_path / name / "params.npz").write_bytes(b"same")
  refs = controllers.resolve([], default_dir=str(tmp_path))
  assert [r.name for r in refs] == ["a", "b"]
  assert refs[0].sha256 == refs[1].sha256
  (tmp_path / "b" / "params.npz").write_bytes(b"other")
  assert controllers.checksum(str(tmp_path / "b")) != refs[0].sha256


def test_bad_specs_raise(tmp_path):
  with pytest.raises(ValueError, match="unknown scripted"):
    controllers.resolve(["scripted:dance"])
  with pytest.raises(ValueError, match="does not exist"):
    controllers.resolve([str(tmp_path / "nope")])
  with pytest.raises(ValueError, match="unique"):
    controllers.resolve(["scripted:zero", "scripted:zero"])
  with pytest.raises(ValueError, match="none shipped"):
    controllers.resolve(None, default_dir=str(tmp_path))
