"""`python -m protocols.replay RESULTS_DIR`: run recorded trials again, check them, film them.

  python -m protocols.replay results/ --procedure gaps --controller blind --level 5 --trial 2
  python -m protocols.replay results/ --procedure gaps --controller blind --outcome fall
      --first 5 [--level 5]
      [--video trial.mp4] [--filmstrip trial.png] [--size W H] [--fps F] [--every S]

A trial is rebuilt from what the results directory recorded: its procedure
(manifest.json, with the number of levels from the row, and the replication
seed of a `protocols.run --seed N` run), its seed (from its key and that
replication seed, as the run made it), the controller's source (manifest.json) and the
scene backend the run used (manifest.json; --backend overrides). It is run
again through protocols.trials.trial.run_trial and its trials.csv row and
footfalls.csv rows, written as text the way the tables write them, must
equal the recorded ones exactly (measured times and lengths at the precision
they were recorded with: 6 decimals, or full before session 19); a
difference is an error naming the fields (exit status 1), with what could
explain it (the controller's checksum or the code version differing from
the manifest's).

--video and --filmstrip film the replay from a fixed side camera looking
along +y, offscreen: with MUJOCO_GL unset, through OSMesa (software; Debian:
`apt-get install -y libosmesa6`), or EGL where OSMesa is not installed. The
video needs `pip install imageio==2.38.1 imageio-ffmpeg==0.8.1` (setup.py's
"video" extra). Exit status 77: no OpenGL context could be made. (The command
chooses before MuJoCo is first imported, `protocols/replay.py`; used as a
library, set MUJOCO_GL before that: MuJoCo reads it once.)
"""
import argparse
import csv
import dataclasses
import json
import os
import sys

from protocols.trials import controllers as controllers_lib
from protocols.trials import footfalls as footfalls_lib
from protocols.trials import manifest as manifest_lib
from protocols.trials import executor, outcomes, procedures, tables, trial
from protocols.watching.film import Film, NoGL
from protocols.storage import pack

NO_GL = 77  # the exit status tools/render_terrains.py uses for the same
MAX_LISTED = 12  # differences listed in a mismatch's message


class Mismatch(ValueError):
  """A replayed trial differs from its recorded rows."""


# --- The recorded run. --------------------------------------------------------------

def _read_rows(path):
  """A table's rows as the strings written; a torn last line (a crashed run
  not yet resumed) is left out."""
  with open(path, newline="") as f:
    return [row for row in csv.DictReader(f) if None not in row.values()]


class Results:
  """A results directory read back, read-only: trials.csv, footfalls.csv and
  manifest.json. Rows are dicts of the strings the run wrote."""

  def __init__(self, directory):
    paths = {name: os.path.join(directory, name)
             for name in ("trials.csv", "footfalls.csv", "manifest.json")}
    paths["trials.csv"] = pack.trials_table(directory)  # rebuilt where it is packed
    missing = [name for name, path in paths.items() if not os.path.exists(path)]
    if missing:
      raise ValueError(f"{directory} is not a results directory: no {', '.join(missing)}")
    self.directory = directory
    self.trials = _read_rows(paths["trials.csv"])
    self._footfalls = {}
    for row in _read_rows(paths["footfalls.csv"]):
      self._footfalls.setdefault(tables.row_key(row), []).append(row)
    with open(paths["manifest.json"]) as f:
      self.manifest = json.load(f)

  def footfalls(self, trial_row):
    """The footfall rows of one trial, in footfall order."""
    rows = self._footfalls.get(tables.row_key(trial_row), [])
    return sorted(rows, key=lambda r: int(r["footfall_index"]))

  def procedure(self, name, num_levels):
    """The Procedure the manifest recorded for `name` at `num_levels` levels."""
    key = f"{name}@{num_levels}"
    entry = self.manifest.get("procedures", {}).get(key)
    if entry is None:
      raise ValueError(f"manifest.json has no procedure {key}; it has "
                       f"{sorted(self.manifest.get('procedures', {}))}")
    return procedure_from_manifest(entry)

  def controller(self, name):
    """The ControllerRef the manifest recorded (its source and checksum then)."""
    entry = self.manifest.get("controllers", {}).get(name)
    if entry is None:
      raise ValueError(f"manifest.json has no controller {name!r}; it has "
                       f"{sorted(self.manifest.get('controllers', {}))}")
    return controllers_lib.ControllerRef(entry["name"], entry["source"], entry["sha256"])

  def runs(self, procedure_name, num_levels, controller):
    """The manifest's run entries that ran this procedure with this controller."""
    key = f"{procedure_name}@{num_levels}"
    return [r for r in self.manifest.get("runs", [])
            if key in r.get("procedures", ()) and controller in r.get("controllers", ())]

  def backend(self, procedure_name, num_levels, controller):
    """The scene backend the trials were run with.

    Raises:
      ValueError: if no run recorded one, or runs into this directory used
        several (the manifest cannot tell which trial came from which).
    """
    used = sorted({r.get("backend") for r in self.runs(procedure_name, num_levels, controller)}
                  - {None})
    if len(used) != 1:
      raise ValueError(f"manifest.json records {len(used)} backends for {procedure_name}@"
                       f"{num_levels} with {controller!r} ({used}); pass --backend")
    return used[0]


def procedure_from_manifest(entry):
  """A procedures.Procedure from its manifest entry (Procedure.as_dict read
  back from JSON: lists for tuples, dicts for criteria and thresholds)."""
  fields = {k: tuple(v) if isinstance(v, list) else v for k, v in entry.items()}
  try:
    fields["criteria"] = outcomes.Criteria(**fields["criteria"])
    fields["thresholds"] = footfalls_lib.Thresholds(**fields["thresholds"])
    return procedures.Procedure(**fields)
  except (KeyError, TypeError) as error:
    raise ValueError(f"manifest procedure {entry.get('name')!r} does not match this code's "
                     f"Procedure: {error}") from error


def select(rows, procedure, controller, num_levels=None, level=None, trial_index=None,
           outcome=None, first=None):
  """The trial rows wanted, in (level, trial) order: one procedure (its name,
  e.g. 'gaps') and controller (its name in the rows), optionally one number
  of levels, one level, one trial, one outcome; the first `first` of them.

  Raises:
    ValueError: for a trial without a level, an unknown procedure,
      controller or outcome, several numbers of levels, or no match.
  """
  if trial_index is not None and level is None:
    raise ValueError("a trial is picked at a level: give --level with --trial")
  if outcome is not None and outcome not in outcomes.OUTCOMES:
    raise ValueError(f"unknown outcome {outcome!r}; choose from {outcomes.OUTCOMES}")
  if first is not None and first < 1:
    raise ValueError("--first must be at least 1")
  chosen = [r for r in rows if r["procedure"] == procedure]
  if not chosen:
    raise ValueError(f"no {procedure!r} trials; the results hold "
                     f"{sorted({r['procedure'] for r in rows})}")
  names = sorted({r["controller"] for r in chosen})
  chosen = [r for r in chosen if r["controller"] == controller]
  if not chosen:
    raise ValueError(f"no {procedure} trials of controller {controller!r}; there are {names}")
  if num_levels is not None:
    chosen = [r for r in chosen if int(r["levels"]) == num_levels]
  sizes = sorted({int(r["levels"]) for r in chosen})
  if len(sizes) > 1:
    raise ValueError(f"{procedure} was run at {sizes} levels: pick one with --levels")
  wanted = dict(level_index=level, trial_index=trial_index, outcome=outcome)
  for column, value in wanted.items():
    if value is not None:
      chosen = [r for r in chosen if r[column] == str(value)]
  if not chosen:
    asked = ", ".join(f"{k} {v}" for k, v in wanted.items() if v is not None) or "any"
    raise ValueError(f"no {procedure} trial of {controller!r} with {asked}")
  chosen.sort(key=lambda r: (int(r["level_index"]), int(r["trial_index"])))
  return chosen[:first] if first else chosen


# --- Replaying and checking. ---------------------------------------------------------

def differences(result, trial_row, footfall_rows):
  """What differs between a TrialResult and its recorded rows, as text the
  way the tables write it (tables._text): '' for NaN, repr for floats.
  Returns a list of 'field: recorded ..., replayed ...' lines (empty: equal)."""
  text = tables._text  # pylint: disable=protected-access  # the one way cells are written
  found = []
  # Rows written before tables.MEASURED_DECIMALS hold full precision: a cell
  # matches at the precision it was written with, and no other.
  replayed, full = tables.trial_row(result), tables.trial_row(result, decimals=None)
  for column in tables.TRIAL_COLUMNS:
    mine = text(replayed[column])
    if trial_row.get(column) not in (mine, text(full[column])):
      found.append(f"{column}: recorded {trial_row.get(column)!r}, replayed {mine!r}")
  new_rows = tables.footfall_rows(result)
  if len(new_rows) != len(footfall_rows):
    found.append(f"footfalls: recorded {len(footfall_rows)}, replayed {len(new_rows)}")
  full_rows = tables.footfall_rows(result, decimals=None)
  for index, (old, new, full) in enumerate(zip(footfall_rows, new_rows, full_rows)):
    for column in tables.FOOTFALL_COLUMNS:
      mine = text(new[column])
      if old.get(column) not in (mine, text(full[column])):
        found.append(f"footfall {index} {column}: recorded {old.get(column)!r}, "
                     f"replayed {mine!r}")
  return found


def explanations(results, trial_row):
  """What could make a replay differ: the controller's checksum now vs the
  manifest's, and the code and package versions now vs the run's."""
  ref = results.controller(trial_row["controller"])
  notes = []
  try:
    now = controllers_lib.checksum(ref.source)
  except OSError as error:
    now = f"unreadable ({error})"
  if now != ref.sha256:
    notes.append(f"controller {ref.name!r} has changed since the run: sha256 "
                 f"{ref.sha256[:12]}... in manifest.json, {now[:12]}... now ({ref.source})")
  runs = results.runs(trial_row["procedure"], trial_row["levels"], trial_row["controller"])
  if runs:
    then, current = runs[-1].get("versions", {}), manifest_lib.versions()
    changed = [f"{k} {then.get(k)!r} -> {v!r}" for k, v in current.items() if then.get(k) != v]
    if changed:
      notes.append("versions differ from the last run's: " + "; ".join(changed))
  if not notes:
    notes.append("the controller's checksum and the code and package versions match the "
                 "manifest's: uncommitted code changes or another machine may explain it")
  return notes


@dataclasses.dataclass(frozen=True)
class Replayed:
  """One trial run again: its recorded row, the new result, what differs."""
  row: dict
  result: trial.TrialResult
  differences: tuple

  @property
  def name(self):
    r = self.row
    return (f"{r['procedure']}@{r['levels']} level {r['level_index']} trial "
            f"{r['trial_index']} of {r['controller']}")

  def summary(self):
    ending = self.result.ending
    return (f"{self.name}: {ending.outcome} ({ending.reason}) at {ending.time:g} s, "
            f"{len(self.result.footfalls)} footfalls: "
            + ("reproduced" if not self.differences else "DIFFERS"))


def check(replayed, results):
  """Raises Mismatch naming what differs (and what may explain it), if anything."""
  if not replayed.differences:
    return
  listed = list(replayed.differences[:MAX_LISTED])
  if len(replayed.differences) > MAX_LISTED:
    listed.append(f"... and {len(replayed.differences) - MAX_LISTED} more")
  raise Mismatch(f"{replayed.name} did not replay as recorded:\n  " + "\n  ".join(listed)
                 + "\nwhy it may differ:\n  " + "\n  ".join(explanations(results, replayed.row)))


def replay(results, rows, backend=None, film=None):
  """Runs each recorded trial row again, as protocols.run ran it (scenes kept
  as its workers keep them); yields a Replayed per row.

  Args:
    results: a Results.
    rows: a list of trial rows of `results` (see `select`).
    backend: module:function making scenes; default: the manifest's.
    film: a Film to record each trial with, or None (the check only);
      with several rows, each trial's paths name it (Film.for_trial).
  """
  workers = {}  # backend -> executor.Worker: scenes kept as protocols.run keeps them
  for row in rows:
    num_levels, level = int(row["levels"]), int(row["level_index"])
    procedure = results.procedure(row["procedure"], num_levels)
    ref = results.controller(row["controller"])
    if not (ref.source.startswith((controllers_lib.SCRIPTED_PREFIX,
                                   controllers_lib.PYTHON_PREFIX))
            or os.path.exists(ref.source)):
      raise ValueError(f"controller {ref.name!r} came from {ref.source}, which is gone")
    chosen = backend or results.backend(procedure.name, num_levels, ref.name)
    if chosen not in workers:
      workers[chosen] = executor.Worker(chosen)
    controller = workers[chosen].controller(ref)
    scene = workers[chosen].scene(procedure, level, controller)
    spec = procedure.trial(level, int(row["trial_index"]))
    if film is None:
      result = trial.run_trial(scene, controller, spec, procedure, ref.name)
    else:
      own = film.for_trial(row) if len(rows) > 1 else film
      filmed = own.scene(scene, procedure.criteria)
      try:
        result = trial.run_trial(filmed, controller, spec, procedure, ref.name)
        filmed.finish(result)
      finally:
        filmed.close()
    yield Replayed(row, result, tuple(differences(result, row, results.footfalls(row))))


def _parser():
  parser = argparse.ArgumentParser(prog="python -m protocols.replay",
                                   description=__doc__.split("\n")[0])
  parser.add_argument("results", help="a results directory (trials.csv, footfalls.csv, "
                      "manifest.json)")
  parser.add_argument("--procedure", required=True, choices=procedures.NAMES)
  parser.add_argument("--controller", required=True, help="the controller's name in the rows")
  parser.add_argument("--levels", type=int, help="the run's number of levels, if several")
  parser.add_argument("--level", type=int, help="level index")
  parser.add_argument("--trial", type=int, help="trial index (with --level)")
  parser.add_argument("--outcome", choices=outcomes.OUTCOMES, help="only trials that ended so")
  parser.add_argument("--first", type=int, help="only the first N trials picked")
  parser.add_argument("--backend", help="module:function making scenes (default: the one "
                      "manifest.json records)")
  parser.add_argument("--video", help="write an MP4 of the trial here")
  parser.add_argument("--filmstrip", help="write a filmstrip PNG of the trial here")
  parser.add_argument("--size", type=int, nargs=2, default=(640, 352), metavar=("W", "H"))
  parser.add_argument("--fps", type=float, default=25.0, help="video frames per second")
  parser.add_argument("--every", type=float, default=0.4, help="s between filmstrip frames")
  return parser


def main(argv=None):
  parser = _parser()
  args = parser.parse_args(argv)
  try:
    results = Results(args.results)
    rows = select(results.trials, args.procedure, args.controller, args.levels, args.level,
                  args.trial, args.outcome, args.first)
    film = None
    if args.video or args.filmstrip:
      film = Film(args.video, args.filmstrip, *args.size, fps=args.fps, every=args.every)
    failed = 0
    for replayed in replay(results, rows, args.backend, film):
      print(replayed.summary())
      if film:
        own = film.for_trial(replayed.row) if len(rows) > 1 else film
        for path in filter(None, (own.video, own.filmstrip)):
          print(f"  wrote {path}")
      try:
        check(replayed, results)
      except Mismatch as error:
        failed += 1
        print(error, file=sys.stderr)
  except NoGL as error:
    print(f"protocols.replay: {error}", file=sys.stderr)
    return NO_GL
  except (ValueError, IndexError) as error:
    parser.exit(2, f"protocols.replay: {error}\n")
  if failed:
    print(f"protocols.replay: {failed} of {len(rows)} trials did not replay as recorded",
          file=sys.stderr)
    return 1
  return 0


if __name__ == "__main__":
  sys.exit(main())
