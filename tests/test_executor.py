"""agents.executor: lockstep and streamed calls on local worker processes."""
import json
import os
import subprocess
import sys

import pytest

from agents import executor
import executor_toys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def workers():
  pool = executor.Processes(executor_toys.Recorder, [("a",), ("b",)], "toy worker",
                            refuse=(ValueError,))
  yield pool
  pool.close()


def test_call_all_gives_each_worker_its_payload_and_answers_in_order(workers):
  answers = workers.call_all("echo", [(1,), (2,)], shared=("s",))
  assert [(tag, args) for tag, args, _ in answers] == [("a", ("s", 1)), ("b", ("s", 2))]
  pids = workers.call_all("pid", [(), ()])
  assert len(set(pids)) == 2 and os.getpid() not in pids
  with pytest.raises(ValueError, match="2 workers"):
    workers.call_all("echo", [(1,)])


def test_stream_runs_each_group_on_one_worker_in_order():
  with executor.Processes(executor_toys.Recorder, [("a",), ("b",)], "toy worker") as pool:
    groups = [[("g0", i) for i in range(3)], [("g1", i) for i in range(2)], [("g2", 0)]]
    answers = list(pool.stream("echo", groups))
  assert sorted(args for _, args, _ in answers) == sorted(p for g in groups for p in g)
  for group in groups:
    mine = [(tag, count) for tag, args, count in answers if args[0] == group[0][0]]
    assert len({tag for tag, _ in mine}) == 1  # one worker ran the whole group
    counts = [count for _, count in mine]
    assert counts == sorted(counts) and len(counts) == len(group)  # in order


def test_a_refusal_is_a_value_error_with_the_workers_message():
  pool = executor.Processes(executor_toys.Recorder, [("a",)], "toy worker", refuse=(ValueError,))
  with pytest.raises(ValueError, match="^no such controller$"):
    pool.call_all("refuse", [("no such controller",)])
  with pytest.raises(ValueError, match="worker b cannot start"):
    executor.Processes(executor_toys.Recorder, [("b", True)], "toy worker", refuse=(ValueError,))


def test_any_other_error_names_the_worker_and_carries_its_traceback():
  pool = executor.Processes(executor_toys.Recorder, [("a",), ("b",)], "toy worker")
  with pytest.raises(RuntimeError, match=r"(?s)toy worker 0 failed:.*ZeroDivisionError"):
    pool.call_all("explode", [(), ()])
  # Without `refuse`, even a ValueError is the worker's failure, not bad input.
  pool = executor.Processes(executor_toys.Recorder, [("a",)], "toy worker")
  with pytest.raises(RuntimeError, match=r"(?s)toy worker 0 failed:.*ValueError: why"):
    pool.call_all("refuse", [("why",)])


def test_a_dead_worker_is_named_with_its_exit_code():
  pool = executor.Processes(executor_toys.Recorder, [("a",), ("b",)], "toy worker")
  with pytest.raises(RuntimeError, match=r"toy worker \d died \(exit code 7\)"):
    list(pool.stream("die", [[()], [()]]))
  assert len(pool) == 0  # closed


def test_start_refuses_an_unknown_executor():
  with pytest.raises(ValueError, match="local"):
    executor.start(executor_toys.Recorder, [("a",)], "toy worker", executor="mpi")


def test_workers_start_with_one_thread_and_the_drivers_environment_is_kept(monkeypatch):
  """The settings reach a child before it builds its worker (numpy and MuJoCo
  are imported while it unpickles); the driver's own stay as they were."""
  monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
  monkeypatch.setenv("MKL_NUM_THREADS", "7")
  with executor.Processes(executor_toys.Recorder, [("a",)], "toy worker") as pool:
    assert pool.call_all("started_with", [("OMP_NUM_THREADS",)]) == ["1"]
    assert pool.call_all("started_with", [("MKL_NUM_THREADS",)]) == ["7"]  # set: kept
  assert "OMP_NUM_THREADS" not in os.environ and os.environ["MKL_NUM_THREADS"] == "7"


def _scenario(name):
  """Runs executor_toys.SCENARIO in a fresh driver (the fork server is per
  driver, started by its first pool); what it printed, as JSON."""
  here = os.path.dirname(os.path.abspath(__file__))
  env = dict(os.environ, PYTHONPATH=os.pathsep.join([here, ROOT, os.environ.get("PYTHONPATH", "")]))
  env.pop("OPENBLAS_NUM_THREADS", None)
  done = subprocess.run([sys.executable, "-c", f"import executor_toys; executor_toys.{name}()"],
                        capture_output=True, text=True, check=False, cwd=here, env=env)
  assert done.returncode == 0, done.stderr[-3000:]
  return json.loads(done.stdout.strip().splitlines()[-1])


def test_workers_fork_from_a_server_and_take_the_drivers_environment_as_it_is_now():
  seen = _scenario("fork_scenario")
  # Forked from one fork server, not from the driver (which has run JAX).
  assert seen["first"][0] == seen["first"][1] == seen["later"] != seen["driver"]
  assert seen["mark"] == "now"  # set after the server started, read at call time
  assert seen["backend_before"] is False
  # Thread counts are read when numpy loads, and the server's numpy has the
  # old one: after a change, workers are spawned and import under the new one.
  assert seen["spawned_parent"] == seen["driver"]
  assert seen["spawned_imported_with"] == "3"


def test_the_preloaded_modules_start_no_jax_backend():
  # The fork server imports them; a process with a backend must not fork.
  script = ("import importlib; from agents import executor; "
            "[importlib.import_module(m) for m in executor.PRELOAD]; "
            "from jax._src import xla_bridge; print(bool(xla_bridge._backends))")
  done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                        check=False, cwd=ROOT)
  assert done.returncode == 0, done.stderr[-2000:]
  assert done.stdout.split()[-1] == "False"


def test_log_2pi_is_the_float32_value_the_controllers_were_trained_with():
  import jax.numpy as jnp  # pylint: disable=import-outside-toplevel
  from agents.ppo import losses  # pylint: disable=import-outside-toplevel
  assert losses._LOG_2PI == float(jnp.log(2 * jnp.pi))  # pylint: disable=protected-access


def test_the_one_thread_xla_flags_join_an_xla_flags_already_set(monkeypatch):
  from agents import ray_runtime  # pylint: disable=import-outside-toplevel
  monkeypatch.setenv("XLA_FLAGS", "--xla_backend_optimization_level=0")
  ray_runtime.single_thread_environment()
  assert os.environ["XLA_FLAGS"].split() == [
      "--xla_backend_optimization_level=0", "--xla_cpu_multi_thread_eigen=false",
      "intra_op_parallelism_threads=1"]
  monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=true")  # the user's choice stays
  ray_runtime.single_thread_environment()
  assert os.environ["XLA_FLAGS"].split() == [
      "--xla_cpu_multi_thread_eigen=true", "intra_op_parallelism_threads=1"]
  monkeypatch.delenv("XLA_FLAGS")
  ray_runtime.single_thread_environment()
  assert os.environ["XLA_FLAGS"] == ray_runtime.SINGLE_THREAD_ENV["XLA_FLAGS"]
