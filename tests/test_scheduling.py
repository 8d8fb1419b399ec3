"""tests/scheduling.py: the costliest test file goes out first."""
import collections
import json
import types

import scheduling


def _queue(**scopes):
  return collections.OrderedDict(
      (name, {f"{name}::t{i}": False for i in range(count)}) for name, count in scopes.items())


def test_the_costliest_scope_moves_to_the_front():
  queue = _queue(many=6, ray=2, few=1)
  costs = {"ray::t0": 40.0, "ray::t1": 2.0, "many::t0": 3.0}
  scheduling.costliest_first(queue, costs)
  assert list(queue) == ["ray", "many", "few"]
  # Unrecorded tests cost the default each: six of them outweigh one.
  del queue["ray"]
  scheduling.costliest_first(queue, {})
  assert list(queue) == ["many", "few"]
  assert scheduling.scope_cost(["a", "b"], {"a": 1.0}) == 1.0 + scheduling.DEFAULT_SECONDS
  empty = collections.OrderedDict()
  scheduling.costliest_first(empty, costs)
  assert not empty


def test_the_recorder_merges_its_tier_into_the_record(tmp_path):
  path = str(tmp_path / "costs.json")
  with open(path, "w") as f:
    json.dump({"slow.py::a": 30.0, "quick.py::b": 1.0}, f)
  recorder = scheduling.Recorder()
  for nodeid, seconds in (("quick.py::b", 0.5), ("quick.py::b", 0.25), ("quick.py::c", 0.01)):
    recorder.add(types.SimpleNamespace(nodeid=nodeid, duration=seconds))
  recorder.write(path)
  # b's setup and call add up; c is under the floor; a, of the other tier, stays.
  assert scheduling.load_costs(path) == {"quick.py::b": 0.75, "slow.py::a": 30.0}
  assert scheduling.load_costs(str(tmp_path / "none.json")) == {}
  with open(path, "w") as f:
    f.write("{torn")
  assert scheduling.load_costs(path) == {}
