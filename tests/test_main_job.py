"""The main job itself: `protocols.run` in the world on real controller directories."""
import csv
import functools
import os

import pytest

import agents
from agents.controllers import composition
from agents import evaluate
from agents.training import trainer
from agents.ppo import config as config_lib
from protocols import run

cassie_suite = pytest.importorskip("cassie_suite")
TINY = dict(num_envs=2, rollout_length=32, sequence_length=16, num_minibatches=1, num_epochs=1,
            hidden_sizes=(8,), critic_hidden_sizes=(8,))


@pytest.fixture(scope="module")
def tiny_controller(tmp_path_factory):
  """A controller directory holding a one-iteration network, as shipped."""
  run_dir = str(tmp_path_factory.mktemp("run"))
  trainer.train(functools.partial(cassie_suite.load, "blind"), "blind",
                 config_lib.PPOConfig(**TINY), run_dir, 1, num_workers=0, eval_episodes=0,
                 show_progress=False, log=lambda _: None)
  directory = str(tmp_path_factory.mktemp("controllers") / "tiny")
  os.makedirs(directory)
  os.replace(os.path.join(run_dir, agents.CHECKPOINT_NAME),
             os.path.join(directory, agents.CHECKPOINT_NAME))
  composition.write_spec(directory, {"root": {"kind": "network", "file": "checkpoint.npz"}})
  return directory


def _trials(out):
  with open(os.path.join(out, "trials.csv"), newline="") as f:
    return list(csv.DictReader(f))


@pytest.mark.slow
def test_the_main_job_runs_a_real_controller_and_resumes_after_an_evaluation(
    tiny_controller, tmp_path):
  out = str(tmp_path / "results")
  args = ["gaps", "--levels", "2", "--trials", "1", "--workers", "1", "--out", out,
          "--no-figure", "--quiet", "--controllers",
          f"{tiny_controller},python:protocols.trials.controllers:ZeroController"]
  assert run.main(args) == 0
  rows = _trials(out)
  assert sorted((r["controller"], r["level_index"]) for r in rows) == [
      ("ZeroController", "0"), ("ZeroController", "1"), ("tiny", "0"), ("tiny", "1")]
  assert {r["outcome"] for r in rows} <= {"success", "fall", "timeout"}
  for r in rows:  # a time is a whole number of 20 ms control steps
    assert abs(float(r["end_time"]) - 0.02 * int(r["control_steps"])) < 1e-9
    assert repr(float(r["end_time"])) == r["end_time"] and len(r["end_time"]) <= 6
  before = open(os.path.join(out, "trials.csv")).read()
  # An evaluation rewritten beside the controller's parts: the run resumes.
  evaluate.main([tiny_controller, "--episodes", "1", "--seconds", "0.1", "--bin-episodes", "1"])
  assert os.path.exists(os.path.join(tiny_controller, "evaluation.json"))
  assert run.main(args) == 0
  assert open(os.path.join(out, "trials.csv")).read() == before
  # A changed part is a different controller: refused, nothing lost.
  spec = composition.read_spec(tiny_controller)
  with open(os.path.join(tiny_controller, "checkpoint.npz"), "ab") as f:
    f.write(b"x")
  composition.write_spec(tiny_controller, spec)
  with pytest.raises(SystemExit):
    run.main(args)
  assert open(os.path.join(out, "trials.csv")).read() == before
