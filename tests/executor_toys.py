"""Workers for tests/test_executor.py, importable by spawned processes."""
import os

# The environment this module was imported with: in a spawned worker, while
# its worker was being unpickled, before any of the executor's code ran there.
IMPORTED_WITH = dict(os.environ)


class Recorder:
  """Answers with what it was asked, which worker it is and what it saw before."""

  def __init__(self, tag, fail_at_start=False):
    if fail_at_start:
      raise ValueError(f"worker {tag} cannot start")
    self.tag, self.seen = tag, []

  def echo(self, *args):
    self.seen.append(args)
    return self.tag, args, len(self.seen)

  def refuse(self, message):
    raise ValueError(message)

  def explode(self):
    raise ZeroDivisionError("physics exploded")

  def die(self):
    os._exit(7)

  def pid(self):
    return os.getpid()

  def started_with(self, name):
    return IMPORTED_WITH.get(name)

  def parent(self):
    return os.getppid()

  def environment(self, name):
    return os.environ.get(name)

  def jax_backend_started_before_me(self):
    """Whether the process this worker was forked from had a JAX backend."""
    from jax._src import xla_bridge  # pylint: disable=import-outside-toplevel
    return bool(xla_bridge._backends)  # pylint: disable=protected-access


def fork_scenario():
  """A driver's pools, for tests/test_executor.py (run in a fresh process)."""
  import json  # pylint: disable=import-outside-toplevel
  import jax.numpy as jnp  # pylint: disable=import-outside-toplevel
  from agents import executor  # pylint: disable=import-outside-toplevel
  jnp.ones(2).block_until_ready()  # this driver has a backend: it must not fork itself
  seen = {"driver": os.getpid()}
  with executor.Processes(Recorder, [("a",), ("b",)], "toy worker") as pool:
    seen["first"] = pool.call_all("parent", [(), ()])
  os.environ["CASSIE_EXECUTOR_MARK"] = "now"
  with executor.Processes(Recorder, [("c",)], "toy worker") as pool:
    (seen["later"],) = pool.call_all("parent", [()])
    (seen["mark"],) = pool.call_all("environment", [("CASSIE_EXECUTOR_MARK",)])
    (seen["backend_before"],) = pool.call_all("jax_backend_started_before_me", [()])
  os.environ["OPENBLAS_NUM_THREADS"] = "3"
  with executor.Processes(Recorder, [("d",)], "toy worker") as pool:
    (seen["spawned_parent"],) = pool.call_all("parent", [()])
    (seen["spawned_imported_with"],) = pool.call_all("started_with", [("OPENBLAS_NUM_THREADS",)])
  print(json.dumps(seen))
