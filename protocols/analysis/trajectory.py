"""`python -m protocols.trajectory RUN_OR_CONTROLLER_DIR`: thresholds over training.

  python -m protocols.trajectory controllers/visual_single_slopes
      [--procedures slopes,...] [--out DIR] [--budget 40] [--backend MODULE:FUNCTION]

A developmental trajectory: the up-down staircase (protocols.trials.staircase) on
each stage of one controller's training, as the infant labs test the same
infants month after month. The stages ("members"), in order of samples:
  - of a training run RUN: each kept snapshot RUN/snapshots/SAMPLES.npz,
    named RUN@SAMPLES (RUN/checkpoint.npz is left out: a run rewrites it
    while it trains, and a name in the rows must keep meaning one network);
  - of a shipped controller directory DIR (controller.json): each snapshot
    DIR/snapshots/SAMPLES.npz, named DIR@SAMPLES, then DIR itself at
    metadata.json's samples. A snapshot that holds the final controller's
    very network (same samples, same arrays) is left out: DIR stands for it;
  - of a residual (a residual part on a base directory in controller.json,
    or a run whose checkpoints record a base): the base, at 0 samples of
    residual training, under its own name.
Samples are as training counted them, plus, for a shipped curriculum, the
samples of its earlier stages (metadata.json: total_samples - samples).

The obstacles (--procedures, default: those of the training regimen) are
the apparatus terrains that the task's regimen (cassie_suite.regimens)
trains on: visual_single_slopes -> slopes, visual_multi or
visual_combined -> all four. The task is metadata.json's "task" or the
latest snapshot's.

Writes into OUT (default DIR/trajectory/) the staircase's usual files
(trials.csv, footfalls.csv, manifest.json: resumable as protocols.run is,
a rerun runs only what is missing), then:
  trajectory.csv  one row per member x procedure: samples, the staircase's
    status and trials, and the Adolph lab's 67 % rule threshold
    (psychometric.rule_threshold, as the staircase applies it) in
    difficulty and natural units. difficulty_lo / difficulty_hi bracket it
    with tested levels: the threshold level (at least 2/3 successes) and
    the next harder increment (under 2/3); for 'above_range' the hardest
    level tested and inf, for 'below_range' -inf and the easiest. They are
    levels, not a confidence interval: protocols.analysis.psychometric has no
    interval for the rule's threshold (its bootstrap is for the fitted
    function, and treats a staircase's levels as fixed).
  trajectory.png  threshold against training samples, one curve per obstacle,
    with the brackets as bars.
"""
import argparse
import dataclasses
import json
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # pylint: disable=wrong-import-position

# pylint: disable=wrong-import-position
from agents.training import plotting  # pylint: disable=wrong-import-position
from protocols.analysis import analyze
from protocols.trials import procedures, staircase, tables
from protocols.analysis import styles as styles_lib
from protocols.trials import controllers as controllers_lib
from protocols.trials import sweep
# pylint: enable=wrong-import-position

OUT_NAME = "trajectory"
CSV_NAME, PLOT_NAME = "trajectory.csv", "trajectory.png"
COLUMNS = ("controller", "role", "samples", "procedure", "apparatus", "status", "trials",
           "successes", "difficulty", "difficulty_lo", "difficulty_hi", "natural_value",
           "natural_lo", "natural_hi", "natural_unit", "note")
SPEC_NAME, METADATA_NAME, CHECKPOINT_NAME = "controller.json", "metadata.json", "checkpoint.npz"


@dataclasses.dataclass(frozen=True)
class Member:
  """One stage of the trajectory: a controller, its training samples, and
  its role: 'base', 'snapshot' or 'final'."""
  ref: controllers_lib.ControllerRef
  samples: int
  role: str


# --- What a directory holds. ---------------------------------------------------

def snapshot_files(directory):
  """{samples: path} of directory/snapshots/SAMPLES.npz.

  Raises:
    ValueError: if there are none (naming what was looked for).
  """
  folder = os.path.join(directory, controllers_lib.SNAPSHOT_DIR)
  names = os.listdir(folder) if os.path.isdir(folder) else []
  found = {int(n[:-4]): os.path.join(folder, n) for n in names
           if n.endswith(".npz") and n[:-4].isdigit()}
  if not found:
    raise ValueError(f"{directory} has no snapshots (no {folder}/SAMPLES.npz): train with "
                     "--snapshot-every, then ship the run again (tools/ship_controller.py "
                     "copies them)")
  return dict(sorted(found.items()))


def _read_json(path):
  try:
    with open(path) as f:
      return json.load(f)
  except (OSError, json.JSONDecodeError) as error:
    raise ValueError(f"{path}: cannot read it ({error})") from error


def _residual_base_dir(directory):
  """The base directory a shipped residual's controller.json names, or None."""
  from agents.controllers import composition  # pylint: disable=import-outside-toplevel
  spec = composition.read_spec(directory)
  for node in composition.iter_nodes(spec["root"]):
    if node["kind"] == "residual" and "controller" in node["base"]:
      return os.path.normpath(os.path.join(directory, node["base"]["controller"]))
  return None  # not a residual, or one whose base is in place (no name to give it)


def _same_network(snapshot, directory):
  """Whether a snapshot holds the network of the shipped controller itself:
  its root is that one network (on its base, for a residual) and every
  array of the snapshot is in the controller's checkpoint, equal."""
  import numpy as np  # pylint: disable=import-outside-toplevel
  from agents.controllers import checkpoint, composition  # pylint: disable=import-outside-toplevel
  root = composition.read_spec(directory)["root"]
  if root["kind"] not in ("network", "residual"):
    return False  # a composition acts otherwise than its walker alone
  mine, _ = checkpoint.load(snapshot)
  final, _ = checkpoint.load(os.path.join(directory, root["file"]))
  return all(k in final and np.array_equal(v, final[k]) for k, v in mine.items())


def _shipped_members(directory):
  metadata = _read_json(os.path.join(directory, METADATA_NAME))
  if "samples" not in metadata or "task" not in metadata:
    raise ValueError(f"{directory}/{METADATA_NAME} lacks 'samples' or 'task': ship the "
                     "controller again (tools/ship_controller.py)")
  samples = int(metadata["samples"])
  offset = int(metadata.get("total_samples", samples)) - samples  # earlier curriculum stages
  members = []
  base = _residual_base_dir(directory)
  if base is not None:
    members.append(Member(_ref(base), 0, "base"))
  for count, path in snapshot_files(directory).items():
    if count == samples and _same_network(path, directory):
      continue
    members.append(Member(_ref(path), offset + count, "snapshot"))
  members.append(Member(_ref(directory), offset + samples, "final"))
  return members, metadata["task"]


def _run_members(directory):
  from agents.controllers import checkpoint, composition  # pylint: disable=import-outside-toplevel
  files = snapshot_files(directory)
  latest = checkpoint.read_metadata(files[max(files)])
  members = [Member(_ref(path), count, "snapshot") for count, path in files.items()]
  if "blind" in latest:  # a residual run: its base, verified against the record
    base = composition.recorded_base(latest, files[max(files)])
    members.insert(0, Member(_ref(base), 0, "base"))
  return members, latest.get("task", "")


def _ref(spec):
  (ref,) = controllers_lib.resolve([spec])
  return ref


def members_of(directory):
  """([Member] in order of samples, training task) of a run or shipped
  controller directory (see the module).

  Raises:
    ValueError: if it is neither, has no snapshots, or its files are unreadable.
  """
  if not os.path.isdir(directory):
    raise ValueError(f"{directory} is not a directory")
  if os.path.isfile(os.path.join(directory, SPEC_NAME)):
    members, task = _shipped_members(directory)
  elif (os.path.isdir(os.path.join(directory, controllers_lib.SNAPSHOT_DIR))
        or os.path.isfile(os.path.join(directory, CHECKPOINT_NAME))):
    members, task = _run_members(directory)
  else:
    raise ValueError(f"{directory} is neither a training run (checkpoint.npz, snapshots/) "
                     f"nor a shipped controller ({SPEC_NAME})")
  names = [m.ref.name for m in members]
  if len(set(names)) != len(names):
    raise ValueError(f"{directory}: its members' names repeat: {names}")
  return sorted(members, key=lambda m: m.samples), task


def regimen_procedures(task):
  """The procedures of the apparatus terrains the task's regimen trains on.

  Raises:
    ValueError: for a task with no regimen, or one with no apparatus.
  """
  from cassie_suite import regimens  # pylint: disable=import-outside-toplevel
  if task not in regimens.VISUAL_TASKS:
    raise ValueError(f"task {task!r} has no training regimen (cassie_suite.regimens); "
                     "pass --procedures")
  frequencies = regimens.REGIMENS[regimens.VISUAL_TASKS[task]].frequencies
  chosen = tuple(n for n in procedures.NAMES
                 if frequencies.get(procedures.APPARATUS[n], 0.0) > 0.0)
  if not chosen:
    raise ValueError(f"task {task!r} trains on no test apparatus; pass --procedures")
  return chosen


# --- The table and the plot. ----------------------------------------------------

def _row(procedure, member, stair, rows):
  counts = stair.counts()
  scale = analyze.NaturalScale(rows) if rows else None
  difficulty = lo = hi = math.nan
  status, level = stair.status, stair.threshold_level
  if level is not None:
    small = procedure.rules.level_steps(procedure.num_levels)[1]
    difficulty = lo = float(stair.difficulties[level])
    hi = float(stair.difficulties[level + small])  # tested: the rule needs it
  elif status == "above_range":
    lo, hi = counts.tested_range[1], math.inf
  elif status == "below_range":
    lo, hi = -math.inf, counts.tested_range[0]
  natural_lo, natural_hi = scale.interval(lo, hi) if scale else (math.nan, math.nan)
  return dict(
      controller=member.ref.name, role=member.role, samples=member.samples,
      procedure=procedure.name, apparatus=procedure.apparatus, status=status,
      trials=counts.num_trials, successes=counts.num_successes, difficulty=difficulty,
      difficulty_lo=lo, difficulty_hi=hi,
      natural_value=scale(difficulty) if scale else math.nan, natural_lo=natural_lo,
      natural_hi=natural_hi, natural_unit=scale.unit if scale else "",
      note=stair.decision.note if stair.decision else "")


def table(procedure_list, members, out):
  """trajectory.csv's rows (dicts), from out/trials.csv; by procedure, then samples."""
  path = os.path.join(out, "trials.csv")
  rows = tables.read_trials(path) if os.path.exists(path) else []
  by_name = {m.ref.name: m for m in members}
  found = staircase.restore_all(procedure_list, [m.ref for m in members], out)
  result = []
  for procedure, name, stair in found:
    mine = [r for r in rows if r["procedure"] == procedure.name
            and r["levels"] == procedure.num_levels and r["controller"] == name]
    result.append(_row(procedure, by_name[name], stair, mine))
  return result


def draw(path, rows, title=""):
  """trajectory.png: threshold (difficulty) against samples, one curve per
  procedure; 'met' as dots with their brackets, off-grid thresholds as
  triangles at the limit tested, the rest (budget spent) as crosses on the
  x axis. Each member's name is under its samples."""
  figure, ax = plt.subplots(figsize=(7.5, 4.8))
  names = list(dict.fromkeys(r["procedure"] for r in rows))
  styles = styles_lib.assign(names)  # one colour per obstacle, never two alike
  for name in names:
    colour = styles[name].colour
    mine = [r for r in rows if r["procedure"] == name]
    x = [r["samples"] for r in mine]
    y = [_plotted(r) for r in mine]
    ax.plot(x, y, color=colour, linestyle=styles[name].linestyle, lw=1.2, alpha=0.6,
            label=name[:-len(staircase.SUFFIX)] if staircase.is_staircase(name) else name)
    for r, xi, yi in zip(mine, x, y):
      if r["status"] == "met":
        ax.errorbar(xi, yi, yerr=[[0.0], [r["difficulty_hi"] - yi]], fmt="o", color=colour,
                    capsize=3, ms=6)
        if math.isfinite(r["natural_value"]):
          ax.annotate(f"{r['natural_value']:.3g} {r['natural_unit']}", (xi, yi),
                      textcoords="offset points", xytext=(6, -10), fontsize=7, color=colour)
      elif r["status"] in ("above_range", "below_range"):
        ax.plot(xi, yi, "^" if r["status"] == "above_range" else "v", color=colour, ms=8,
                mfc="none", mew=1.5)
      else:
        ax.plot(xi, 0.0, "x", color=colour, ms=7, mew=1.5)
  _sample_ticks(ax, rows)
  ax.margins(x=0.12)
  ax.set_xlabel("training samples")
  ax.set_ylabel("67 % rule threshold (difficulty)")
  ax.set_ylim(-0.03, 1.03)
  ax.grid(alpha=0.3)
  ax.set_title(title + "\n(bar: up to the next harder increment, which failed the 67 % rule; "
               "triangles: beyond the range tested; x: budget spent)", fontsize=8)
  ax.legend(fontsize=8, loc="upper left")
  figure.tight_layout()
  plotting.save_figure(figure, path, dpi=130)
  plt.close(figure)


def _sample_ticks(ax, rows):
  """A tick at each member's samples, with the base's and the shipped
  controller's full names under theirs. A snapshot's name (controller@samples)
  repeats its tick's number and is left out. Ticks closer than a label's
  width are turned upright so that their numbers do not run into each other."""
  members = {}  # samples -> the members there, once each
  for r in rows:
    here = members.setdefault(r["samples"], [])
    if r["controller"] not in here:
      here.append(r["controller"])
  ticks = sorted(members)
  if not ticks:
    return
  ax.set_xticks(ticks)
  labels = ax.set_xticklabels([f"{s:,}\n" + "\n".join(n for n in members[s] if "@" not in n)
                               for s in ticks], fontsize=7)
  span = (ticks[-1] - ticks[0]) if len(ticks) > 1 else 0
  crowded = span > 0 and min(b - a for a, b in zip(ticks, ticks[1:])) < 0.12 * span
  if crowded:
    for label in labels:
      label.set_rotation(90)
      label.set_verticalalignment("top")


def _plotted(row):
  """Where a row's marker goes: the threshold, else the limit tested, else NaN."""
  status = row["status"]
  if status == "met":
    return row["difficulty"]
  return {"above_range": row["difficulty_lo"], "below_range": row["difficulty_hi"]}.get(
      status, math.nan)


# --- The command. ----------------------------------------------------------------

def run(source, procedure_names=None, out=None, budget=staircase.DEFAULT_BUDGET,
        backend=sweep.DEFAULT_BACKEND, progress=True, argv=None):
  """Runs or resumes every member's staircases; writes trajectory.csv and
  .png; returns (rows, csv path, png path). procedure_names: default the
  regimen's (regimen_procedures).

  Raises:
    ValueError: for bad input (see members_of, regimen_procedures), or
      results in `out` that other controllers or rules wrote.
  """
  members, task = members_of(source)
  procedure_names = procedure_names or regimen_procedures(task)
  procedure_list = [staircase.procedure(n, trials=budget) for n in procedure_names]
  out = out or os.path.join(source, OUT_NAME)
  os.makedirs(out, exist_ok=True)
  staircase.run(procedure_list, [m.ref for m in members], out, backend=backend,
                progress=progress, argv=argv)
  rows = table(procedure_list, members, out)
  csv_path, png_path = os.path.join(out, CSV_NAME), os.path.join(out, PLOT_NAME)
  tables.write_table(csv_path, COLUMNS, rows)
  draw(png_path, rows, title=f"{os.path.basename(os.path.abspath(source))}: staircase "
       "thresholds over training")
  return rows, csv_path, png_path


def summary(rows):
  """A short text table of trajectory.csv's rows."""
  lines = [f"{'controller':<30} {'samples':>8} {'procedure':<18} {'trials':>6} "
           f"{'status':<13} {'threshold':>9} {'natural':>10}"]
  for r in rows:
    d, v = r["difficulty"], r["natural_value"]
    threshold = f"{d:.3f}" if math.isfinite(d) else "-"
    natural = f"{v:.3g} {r['natural_unit']}" if math.isfinite(v) else "-"
    lines.append(f"{r['controller'][:30]:<30} {r['samples']:>8} {r['procedure']:<18} "
                 f"{r['trials']:>6} {r['status']:<13} {threshold:>9} {natural:>10}")
  return "\n".join(lines)


def _procedure_names(text):
  names = tuple(n.strip() for n in text.split(",") if n.strip())
  unknown = [n for n in names if n not in procedures.NAMES]
  if unknown or not names:
    raise argparse.ArgumentTypeError(f"choose from {','.join(procedures.NAMES)}, got {text!r}")
  return names


def main(argv=None):
  argv = sys.argv[1:] if argv is None else argv
  parser = argparse.ArgumentParser(prog="python -m protocols.trajectory",
                                   description=__doc__.split("\n")[0])
  parser.add_argument("source", help="a training run or a shipped controller directory")
  parser.add_argument("--procedures", type=_procedure_names,
                      help="comma-separated obstacles (default: the training regimen's)")
  parser.add_argument("--out", help=f"results directory (default: SOURCE/{OUT_NAME})")
  parser.add_argument("--budget", type=int, default=staircase.DEFAULT_BUDGET,
                      help=f"at most this many trials per staircase (default "
                      f"{staircase.DEFAULT_BUDGET})")
  parser.add_argument("--backend", default=sweep.DEFAULT_BACKEND,
                      help="module:function making a scene per level (default: the world; "
                      "protocols.trials.fake_world:make_scene is a physics-free stand-in)")
  parser.add_argument("--quiet", action="store_true", help="no progress bar")
  args = parser.parse_args(argv)
  if args.budget < 1:
    parser.error("--budget must be at least 1")
  try:
    rows, csv_path, png_path = run(args.source, args.procedures, args.out, args.budget,
                                   args.backend, progress=not args.quiet,
                                   argv=["protocols.trajectory"] + list(argv))
  except ValueError as error:
    parser.exit(2, f"protocols.trajectory: {error}\n")
  except KeyboardInterrupt:
    parser.exit(130, "\nprotocols.trajectory: interrupted; completed trials are saved, "
                "rerun the same command to resume\n")
  print(summary(rows))
  print(csv_path)
  print(png_path)
  return 0


if __name__ == "__main__":
  sys.exit(main())
