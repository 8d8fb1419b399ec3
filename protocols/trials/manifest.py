"""manifest.json: what a results directory holds and how it was made.

One manifest per results directory, merged across runs: the procedures
(each with its outcome criteria and footfall thresholds), the outcome,
footfall and measure definitions, the controllers with their checksums,
package versions, and one entry per run. Rerunning into the same directory
with a controller of the same name but other parameters, or a procedure of
the same name and number of levels but another definition, or with another
replication seed (`protocols.run --seed`), is refused: the rows would no
longer mean one thing. A controller enters the manifest only once it has
produced a trial (`Recorder`), and an entry with no rows behind it (left
by a run that failed before its first trial) does not refuse its successor.
"""
import dataclasses
import datetime
import importlib.metadata
import json
import os
import platform
import sys

import protocols
from protocols.trials import footfalls, measures, outcomes

FORMAT = 1
PACKAGES = ("cassie-suite", "numpy", "mujoco", "dm-control", "dm-env", "jax", "jaxlib",
            "dm-haiku", "optax", "rlax", "matplotlib")


def versions():
  found = {"python": sys.version.split()[0], "platform": platform.platform()}
  for package in PACKAGES:
    try:
      found[package] = importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
      found[package] = None
  found["code_commit"] = _commit()
  return found


def _commit():
  """The repository's commit, read from .git without running git ('' if none)."""
  git = os.path.join(protocols.CHECKOUT_DIR, ".git")
  try:
    with open(os.path.join(git, "HEAD")) as f:
      head = f.read().strip()
    if head.startswith("ref: "):
      with open(os.path.join(git, head[5:])) as f:
        return f.read().strip()
    return head
  except OSError:
    return ""


def procedure_key(procedure):
  return f"{procedure.name}@{procedure.num_levels}"


def build(procedures, controller_refs, backend, argv=None, seed=0):
  """A manifest for one run; `seed` is its replication seed (0: the study's)."""
  return {
      "format": FORMAT,
      "seed": seed,
      "procedures": {procedure_key(p): p.as_dict() for p in procedures},
      "definitions": {
          "outcomes": outcomes.definitions(outcomes.Criteria()),
          "footfalls": footfalls.__doc__,
          "measures": measures.__doc__,
      },
      "controllers": {r.name: dataclasses.asdict(r) for r in controller_refs},
      "runs": [{
          "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
          "argv": list(argv if argv is not None else sys.argv),
          "backend": backend,
          "procedures": [procedure_key(p) for p in procedures],
          "controllers": [r.name for r in controller_refs],
          "seed": seed,
          "versions": versions(),
      }],
  }


def _comparable(procedure):
  # More trials per level may be added later: their seeds do not depend on it.
  fields = {k: v for k, v in procedure.items() if k != "trials_per_level"}
  # An entry written before a criterion existed is read at its default: the
  # refusal's (outcomes.ADDED_CRITERIA) ends only trials that stood still
  # before the edge, and no trial of the study's did (outcomes.Criteria).
  if isinstance(fields.get("criteria"), dict):
    defaults = outcomes.Criteria().as_dict()
    fields["criteria"] = dict({k: defaults[k] for k in outcomes.ADDED_CRITERIA},
                              **fields["criteria"])
  return fields


def merge(old, new, with_rows=None):
  """`new` merged into `old` (a manifest read back).

  with_rows: the names of the controllers that have rows in the results
  (None: all of old's). An old entry of another controller has nothing
  written under it, so a changed controller of that name replaces it.

  Raises:
    ValueError: if they disagree about the replication seed, a controller
      with rows, or a procedure.
  """
  if old.get("format") != FORMAT:
    raise ValueError(f"manifest format {old.get('format')!r} is not {FORMAT}")
  merged = json.loads(json.dumps(old))
  new = json.loads(json.dumps(new, default=_jsonable))  # tuples -> lists, as read back
  # Written before replications existed: the study's seeds, 0.
  seeds = merged.get("seed", 0), new.get("seed", 0)
  if seeds[0] != seeds[1]:
    raise ValueError(f"these results were written with --seed {seeds[0]}, this run has "
                     f"--seed {seeds[1]}: trials of two replications would share their "
                     "keys; use another --out for each seed")
  merged["seed"] = seeds[1]
  for name, ref in new["controllers"].items():
    known = merged["controllers"].get(name)
    if with_rows is not None and name not in with_rows:
      known = None
    if known is not None and known["sha256"] != ref["sha256"]:
      raise ValueError(f"controller {name!r} has changed since these results were written "
                       f"({known['source']} had sha256 {known['sha256'][:12]}..., "
                       f"{ref['source']} has {ref['sha256'][:12]}...); use another --out, or set "
                       f"the old results aside: python -m protocols.retire {name} --out DIR")
    merged["controllers"][name] = ref
  for key, procedure in new["procedures"].items():
    known = merged["procedures"].get(key)
    if known is not None and _comparable(known) != _comparable(procedure):
      raise ValueError(f"procedure {key} differs from the one these results were written "
                       "with; use another --out")
    if known is not None:
      procedure = dict(procedure, trials_per_level=max(
          procedure["trials_per_level"], known["trials_per_level"]))
    merged["procedures"][key] = procedure
  merged["definitions"] = new["definitions"]
  merged["runs"].extend(new["runs"])
  return merged


def read(path):
  """The manifest at `path`, or None if there is none."""
  if not os.path.exists(path):
    return None
  with open(path) as f:
    try:
      return json.load(f)
    except json.JSONDecodeError as error:
      raise ValueError(f"{path} is not valid JSON ({error}): not a manifest this code "
                       "wrote; use another --out") from None


def update(path, new, with_rows=None):
  """Merges `new` into the manifest at `path` (if any) and writes it atomically."""
  new = json.loads(json.dumps(new, default=_jsonable))  # as it will read back
  old = read(path)
  if old is not None:
    new = merge(old, new, with_rows)
  write(path, new)
  return new


class Recorder:
  """One run's manifest, written as its controllers produce their first rows.

  A controller that fails to build or to run its first trial leaves no
  checksum behind, so its mended successor is not refused as "changed"
  with no row written; a run that fails before any trial leaves no
  manifest at all. Everything that would refuse the run is checked when it
  is made, before any trial runs.
  """

  def __init__(self, path, new, with_rows):
    """new: `build`'s manifest of the whole run; with_rows: the names of the
    controllers with rows in the results already (see `merge`).

    Raises:
      ValueError: if the run is refused (see `merge`).
    """
    self.path = path
    self._new = json.loads(json.dumps(new, default=_jsonable))
    self._with_rows = set(with_rows)
    self._old = read(path)
    if self._old is not None:
      merge(self._old, self._new, self._with_rows)
    self._recorded = []

  def record(self, name):
    """Writes the manifest with controller `name` in it, the first time only."""
    if name in self._recorded:
      return
    self._recorded.append(name)
    new = json.loads(json.dumps(self._new))
    new["controllers"] = {n: new["controllers"][n] for n in self._recorded}
    new["runs"][0]["controllers"] = list(self._recorded)
    write(self.path, new if self._old is None else merge(self._old, new, self._with_rows))


def write(path, manifest):
  """Writes a whole manifest atomically: a reader never sees half of one."""
  temporary = path + ".tmp"
  with open(temporary, "w") as f:
    json.dump(manifest, f, indent=1, default=_jsonable)
    f.write("\n")
    f.flush()
    os.fsync(f.fileno())
  os.replace(temporary, path)


def _jsonable(value):
  if hasattr(value, "tolist"):
    return value.tolist()
  raise TypeError(f"cannot write {type(value).__name__} to JSON")
