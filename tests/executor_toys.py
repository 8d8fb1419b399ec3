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
