"""manifest.json: what a results directory holds and how it was made.

One manifest per results directory, merged across runs: the procedures
(each with its outcome criteria and footfall thresholds), the outcome,
footfall and measure definitions, the controllers with their checksums,
package versions, and one entry per run. Rerunning into the same directory
with a controller of the same name but other parameters, or a procedure of
the same name and number of levels but another definition, is refused:
the rows would no longer mean one thing.
"""
import dataclasses
import datetime
import importlib.metadata
import json
import os
import platform
import sys

from protocols import footfalls, measures, outcomes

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
  git = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), ".git")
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


def build(procedures, controller_refs, backend, argv=None):
  """A manifest for one run."""
  return {
      "format": FORMAT,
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
          "versions": versions(),
      }],
  }


def _comparable(procedure):
  # More trials per level may be added later: their seeds do not depend on it.
  return {k: v for k, v in procedure.items() if k != "trials_per_level"}


def merge(old, new):
  """`new` merged into `old` (a manifest read back).

  Raises:
    ValueError: if they disagree about a controller or a procedure.
  """
  if old.get("format") != FORMAT:
    raise ValueError(f"manifest format {old.get('format')!r} is not {FORMAT}")
  merged = json.loads(json.dumps(old))
  new = json.loads(json.dumps(new, default=_jsonable))  # tuples -> lists, as read back
  for name, ref in new["controllers"].items():
    known = merged["controllers"].get(name)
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


def update(path, new):
  """Merges `new` into the manifest at `path` (if any) and writes it atomically."""
  new = json.loads(json.dumps(new, default=_jsonable))  # as it will read back
  if os.path.exists(path):
    with open(path) as f:
      new = merge(json.load(f), new)
  write(path, new)
  return new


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
