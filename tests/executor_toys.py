"""Workers for tests/test_executor.py, importable by spawned processes."""
import os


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
