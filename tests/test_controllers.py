"""Naming, checksumming and loading controllers."""
import numpy as np
import pytest

from protocols.trials import controllers


def test_scripted_zero_controller():
  (ref,) = controllers.resolve(["scripted:zero"])
  controller = controllers.load(ref)
  controller.reset()
  np.testing.assert_array_equal(controller.act(None), np.zeros(10))
  assert controllers.task_name(controller) == "blind"


def test_the_task_is_the_controllers_own():
  trained = type("Trained", (), {"task_name": "visual_combined"})()
  assert controllers.task_name(trained) == "visual_combined"
  assert controllers.task_name(object()) == "blind"


def _toy_controller_dir(directory, content=b"same"):
  from agents.controllers import composition
  directory.mkdir()
  (directory / "params.npz").write_bytes(content)
  composition.write_spec(str(directory), {"root": {"kind": "network", "file": "params.npz"}})


def test_controller_directories_are_named_and_checksummed_by_what_they_compose(tmp_path):
  for name in ("a", "b"):
    _toy_controller_dir(tmp_path / name)
  (tmp_path / "notes").mkdir()  # no controller.json: not a controller
  refs = controllers.resolve([], default_dir=str(tmp_path))
  assert [r.name for r in refs] == ["a", "b"]
  assert refs[0].sha256 == refs[1].sha256
  # A report beside the parts (an evaluation rewritten) changes nothing...
  (tmp_path / "b" / "evaluation.json").write_text("{}")
  assert controllers.checksum(str(tmp_path / "b")) == refs[0].sha256
  # ...a part does.
  (tmp_path / "b" / "params.npz").write_bytes(b"other")
  assert controllers.checksum(str(tmp_path / "b")) != refs[0].sha256


def test_one_checksum_rule_a_run_directory_is_its_checkpoint(tmp_path):
  """A training run's directory is what its checkpoint is: the metrics and
  curves written beside it change nothing; a directory that holds neither a
  controller.json nor a checkpoint is no controller."""
  import hashlib  # pylint: disable=import-outside-toplevel
  run_dir = tmp_path / "run"
  run_dir.mkdir()
  (run_dir / "checkpoint.npz").write_bytes(b"weights")
  (ref,) = controllers.resolve([str(run_dir)])
  assert ref.name == "run" and ref.sha256 == hashlib.sha256(b"weights").hexdigest()
  (run_dir / "metrics.csv").write_text("iteration\n1\n")
  assert controllers.checksum(str(run_dir)) == ref.sha256
  (ref_file,) = controllers.resolve([str(run_dir / "checkpoint.npz")])
  assert ref_file.sha256 == ref.sha256 and ref_file.name == "run@checkpoint"
  (tmp_path / "notes").mkdir()
  with pytest.raises(ValueError, match="no controller"):
    controllers.resolve([str(tmp_path / "notes")])


def test_agents_builds_every_spec_the_resolver_names():
  import agents  # pylint: disable=import-outside-toplevel
  zero = agents.load_controller("scripted:zero")
  np.testing.assert_array_equal(zero.act(None), np.zeros(10))
  with pytest.raises(ValueError, match="unknown scripted"):
    agents.load_controller("scripted:dance")


def test_the_shipped_directory_can_be_named_by_an_environment_variable(tmp_path, monkeypatch):
  _toy_controller_dir(tmp_path / "mine")
  monkeypatch.setenv(controllers.CONTROLLERS_VARIABLE, str(tmp_path))
  assert controllers.shipped_dir() == str(tmp_path)
  assert [r.name for r in controllers.resolve(None)] == ["mine"]
  monkeypatch.setenv(controllers.CONTROLLERS_VARIABLE, str(tmp_path / "nowhere"))
  with pytest.raises(ValueError, match="CASSIE_SUITE_CONTROLLERS"):
    controllers.resolve(None)


def test_an_outside_controller_is_named_by_its_entry_point():
  (ref,) = controllers.resolve(["python:protocols.trials.controllers:ZeroController"])
  assert ref.name == "ZeroController"
  controller = controllers.load(ref)
  np.testing.assert_array_equal(controller.act(None), np.zeros(10))
  with pytest.raises(ValueError, match="package.module:factory"):
    controllers.resolve(["python:protocols.trials.controllers"])


def test_bad_specs_raise(tmp_path):
  with pytest.raises(ValueError, match="unknown scripted"):
    controllers.resolve(["scripted:dance"])
  with pytest.raises(ValueError, match="does not exist"):
    controllers.resolve([str(tmp_path / "nope")])
  with pytest.raises(ValueError, match="unique"):
    controllers.resolve(["scripted:zero", "scripted:zero"])
  with pytest.raises(ValueError, match="none shipped"):
    controllers.resolve(None, default_dir=str(tmp_path))


def test_scripted_stand_is_checksummed_with_the_network_it_runs(tmp_path, monkeypatch):
  (ref,) = controllers.resolve(["scripted:stand"])
  assert ref.name == ref.source == "scripted:stand"
  standing = tmp_path / "blind" / "standing" / "checkpoint.npz"
  standing.parent.mkdir(parents=True)
  monkeypatch.setenv(controllers.CONTROLLERS_VARIABLE, str(tmp_path))
  assert controllers.standing_network() == str(standing)
  with pytest.raises(ValueError, match="not there"):
    controllers.resolve(["scripted:stand"])
  sums = []
  for content in (b"one", b"two"):
    standing.write_bytes(content)
    sums.append(controllers.checksum("scripted:stand"))
  assert len({ref.sha256, *sums}) == 3  # another network, another controller


class _Flat:
  """A stand-in network: records the observation it is shown."""

  task_options = {}

  def reset(self):
    self.seen = []

  def act(self, timestep):
    self.seen.append(timestep.observation)
    return np.ones(10)


def test_scripted_stand_shows_its_network_a_zero_command():
  import dm_env  # pylint: disable=import-outside-toplevel
  network = _Flat()
  stand = controllers.StandStill(network)
  stand.reset()
  observation = {"command": np.array([0.8, 0.0, 0.1]), "clock": np.ones(4)}
  np.testing.assert_array_equal(stand.act(dm_env.restart(observation)), np.ones(10))
  (seen,) = network.seen
  np.testing.assert_array_equal(seen["command"], np.zeros(3))
  np.testing.assert_array_equal(seen["clock"], np.ones(4))
  assert observation["command"][0] == 0.8  # the task's own is left alone
