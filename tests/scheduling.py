"""Longest files first: the order in which pytest-xdist hands out test files
(not a test module).

`--dist loadfile` gives each worker whole files, by default in order of
their number of tests. The integration tier's costliest files (Ray clusters,
whole training runs) hold few tests, so they went out last and one worker
ran them while the other sat idle. Handing out the costliest file first (the
longest-processing-time rule) keeps both busy to the end. The costs are the
seconds each test took in a recorded run (`tests/test_costs.json`, written
by running the suite with CASSIE_TEST_COSTS=PATH); a stale or missing entry
only changes the order, never what runs.
"""
import json
import os

# A test missing from the record: most tests take well under a second.
DEFAULT_SECONDS = 0.5
COSTS_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "test_costs.json")


def load_costs(path=COSTS_PATH):
  """{test id: seconds} as recorded, or {} where there is no record."""
  try:
    with open(path, encoding="utf-8") as f:
      return {str(k): float(v) for k, v in json.load(f).items()}
  except (OSError, ValueError, AttributeError):
    return {}


def scope_cost(nodeids, costs):
  return sum(costs.get(nodeid, DEFAULT_SECONDS) for nodeid in nodeids)


def costliest_first(workqueue, costs):
  """Moves the costliest scope of an OrderedDict {scope: {test id: done}} to
  its front (ties keep their order)."""
  if not workqueue:
    return
  costliest = max(workqueue, key=lambda scope: scope_cost(workqueue[scope], costs))
  workqueue.move_to_end(costliest, last=False)


class Recorder:
  """Seconds per test id (setup, call and teardown together), from the run's
  reports."""

  def __init__(self):
    self.seconds = {}

  def add(self, report):
    self.seconds[report.nodeid] = self.seconds.get(report.nodeid, 0.0) + report.duration

  def write(self, path, floor=0.05):
    """Merges this run's times into `path` (a run of one tier keeps the
    other's), leaving out tests under `floor` seconds."""
    merged = load_costs(path)
    merged.update({k: round(v, 2) for k, v in self.seconds.items()})
    merged = {k: v for k, v in sorted(merged.items()) if v >= floor}
    with open(path + ".tmp", "w", encoding="utf-8") as f:
      json.dump(merged, f, indent=0, sort_keys=True)
      f.write("\n")
    os.replace(path + ".tmp", path)


def make_scheduler(config, log, costs):
  from xdist.scheduler import LoadFileScheduling  # pylint: disable=import-outside-toplevel

  class CostliestFileFirst(LoadFileScheduling):
    def _assign_work_unit(self, node):
      costliest_first(self.workqueue, costs)
      super()._assign_work_unit(node)

  return CostliestFileFirst(config, log)
