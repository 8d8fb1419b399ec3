import atexit
import os
import shutil
import signal
import tempfile

import pytest

import scheduling

os.environ.setdefault("MUJOCO_GL", "disable")

# One persistent XLA compilation cache for the tests: shared by this process
# and the workers it spawns (they inherit the variables), and kept between
# runs. Many tests build the same tiny agent, and without it each build
# compiles the update again; a later run of the suite then compiles almost
# nothing (tests/test_ship_controller.py: 287 s cold, 153 s warm). A cached
# program is the same program: JAX keys it by its HLO, the compile options
# and the jaxlib version, so a changed function compiles afresh and results
# do not change. Past 1 GB the oldest entries go when a run starts (JAX's
# own size cap locks the directory on every read and write of every test
# process). JAX_COMPILATION_CACHE_DIR set outside (CI sets one per run) wins.
CACHE_LIMIT = 1 << 30


def _cache_directory():
  root = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
  path = os.path.join(root, "cassie-suite", "xla-tests")
  try:
    os.makedirs(path, exist_ok=True)
    return path
  except OSError:  # no writable home: this run's own, removed at its end
    path = tempfile.mkdtemp(prefix="cassie-suite-xla-")
    atexit.register(shutil.rmtree, path, ignore_errors=True)
    return path


def prune(path, limit=CACHE_LIMIT):
  """Removes the oldest files of `path` until it holds at most `limit` bytes."""
  entries = sorted((entry.stat().st_mtime, entry.stat().st_size, entry.path)
                   for entry in os.scandir(path) if entry.is_file())
  total = sum(size for _, size, _ in entries)
  for _, size, file_path in entries:
    if total <= limit:
      break
    os.remove(file_path)
    total -= size


if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
  os.environ["JAX_COMPILATION_CACHE_DIR"] = _cache_directory()
  if "PYTEST_XDIST_WORKER" not in os.environ:  # once a run, by the process that starts it
    prune(os.environ["JAX_COMPILATION_CACHE_DIR"])
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")

# The tests' programs are tiny (8-32 units, a few hundred samples), so LLVM's
# optimisation of them costs more than it saves: at level 0 a cold tiny
# training run took 11.7 s against 16.5 s. Set for this process and every
# worker it starts; the same program still gives the same numbers in each,
# and an XLA_FLAGS set outside that names a level wins.
XLA_TEST_FLAG = "--xla_backend_optimization_level=0"


def with_test_xla_flag(flags):
  """XLA_FLAGS with the tests' optimisation level, unless `flags` names one."""
  if "xla_backend_optimization_level" in flags:
    return flags
  return (flags + " " + XLA_TEST_FLAG).strip()


os.environ["XLA_FLAGS"] = with_test_xla_flag(os.environ.get("XLA_FLAGS", ""))


def pytest_configure(config):
  # Checks that pin the behaviour of shipped controller files (not of the
  # code): they run in CI like the rest; a new shipment updates them on
  # purpose. `-m shipped` runs only them, `-m "not shipped"` the rest.
  config.addinivalue_line(
      "markers", "shipped: pins the behaviour of a shipped controller file")
  # The integration tier: whole training runs, learning to a criterion, Ray
  # clusters, commands end to end (each over ~5 s alone). README's test
  # command leaves them out (-m "not slow", under 5 minutes); CI runs them
  # after it (.ci/run), so nothing goes untested.
  config.addinivalue_line(
      "markers", "slow: an integration test over ~5 s, run by CI after the quick suite")


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_make_scheduler(config, log):
  # Whole files as before, the costliest first (tests/scheduling.py).
  if config.getoption("dist") == "loadfile":
    return scheduling.make_scheduler(config, log, scheduling.load_costs())
  return None


_RECORDER = scheduling.Recorder()


def pytest_runtest_logreport(report):
  # In the process that started the run: xdist forwards its workers' reports.
  if os.environ.get("CASSIE_TEST_COSTS") and "PYTEST_XDIST_WORKER" not in os.environ:
    _RECORDER.add(report)


def pytest_sessionfinish(session):
  path = os.environ.get("CASSIE_TEST_COSTS")
  if path and "PYTEST_XDIST_WORKER" not in os.environ and _RECORDER.seconds:
    _RECORDER.write(path)


@pytest.fixture(scope="session")
def ray_instance(tmp_path_factory):
  """A local Ray of 2 CPUs for the whole session, stopped at its end.

  Skipped, with the reason, only where Ray is not installed or cannot start
  within a minute. Its workers find this directory's helper modules
  (toy_envs, ray_toys) on their path.
  """
  try:
    import ray  # pylint: disable=import-outside-toplevel
  except ImportError:
    pytest.skip('Ray is not installed (pip install -e ".[ray]")')
  import ray_toys  # pylint: disable=import-outside-toplevel
  here = os.path.dirname(os.path.abspath(__file__))
  marker = str(tmp_path_factory.mktemp("ray") / "died")
  path = os.pathsep.join([here, os.path.dirname(here)] + [os.environ.get("PYTHONPATH", "")])
  os.environ[ray_toys.MARKER_VARIABLE] = marker
  def give_up(*unused):
    raise TimeoutError("no answer in 60 s")

  # In this thread, not a helper one: Ray's processes die with the thread
  # that started them. An alarm bounds the wait instead.
  previous = signal.signal(signal.SIGALRM, give_up)
  signal.alarm(60)
  try:
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": path, ray_toys.MARKER_VARIABLE: marker,
                                       "MUJOCO_GL": "disable"}})
  except Exception as error:  # pylint: disable=broad-except
    pytest.skip(f"Ray cannot start here: {error}")
  finally:
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)
  try:
    yield ray
  finally:
    ray.shutdown()
