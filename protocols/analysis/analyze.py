"""`python -m protocols.analyze RESULTS_DIR [--out DIR]`: affordance functions and thresholds.

For each controller and procedure in RESULTS_DIR/trials.csv, fits success
(outcome == 'success'; falls, refusals and time-outs are failures) against
difficulty with protocols.analysis.psychometric's function; where the controller
refused any trial there, it fits go / no-go the same way, as the infant labs
report both: go is an attempt (success, fall or time-out), no-go a refusal
(outcomes.is_go). It writes into DIR (default RESULTS_DIR):
  thresholds.csv  one row per controller x procedure x response x (method,
    criterion); response 'success' for success against everything, 'go'
    for go against no-go (fit and rule rows only, and only where something
    was refused; their `successes` counts the go trials). A file written
    before responses existed has no response column: all its rows are
    'success' (`response_of` reads either). The methods:
    method 'fit': the fitted function's 50 % and 67 % points with 95 %
      parametric-bootstrap intervals, its width, slope and lapse (each with
      an interval), deviance and bootstrap p-value;
    method 'rule': the Adolph lab's 67 % criterion on observed rates
      (psychometric.rule_threshold; for a staircase, its small step is the
      finest spacing of the levels it tested), no interval;
    method 'quest' (QUEST+ runs, procedures named *_quest): the 50 % and
      67 % points from QUEST+'s posterior (protocols.trials.quest: posterior mean,
      95 % credible interval; off the grid [0, 1], not the tested range,
      means beyond it), the parameters' posterior means in midpoint, width
      and lapse.
  thresholds.png  top: success rate per level (Wilson 95 %, marker area by
    trials) under the fitted functions, and where a controller refused, its
    go rate (hollow markers) under its go fit (dotted); bottom: the success
    thresholds per controller,
    named in full; each controller in its own colour, line style and
    marker (protocols.analysis.styles).
Columns: status is 'ok' / 'met' when `difficulty` holds the estimate and
otherwise says why it is empty (above_range, below_range, no_fit,
undetermined; `note` says more); an interval limit of -inf or inf lies
beyond the tested range. natural_* are the same in the apparatus's unit,
read off the rows' own (difficulty, natural_value) pairs (linear between
levels), with natural_lo <= natural_hi (a bridge narrows as difficulty
rises, so its natural_lo comes from difficulty_hi). width_natural is the
width in that unit. Trials of one procedure name at the same difficulty are
pooled whatever run or grid size they came from. The bootstrap is seeded
from --seed, the controller and the procedure, so reruns give the same file.
"""
import argparse
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # pylint: disable=wrong-import-position
import numpy as np  # pylint: disable=wrong-import-position

from agents.training import plotting  # pylint: disable=wrong-import-position
from protocols.trials import (  # pylint: disable=wrong-import-position
    geometry, measures, outcomes, procedures, quest, staircase, tables)
from protocols.analysis import psychometric
from protocols.storage import pack  # pylint: disable=wrong-import-position
from protocols.analysis import styles as styles_lib  # pylint: disable=wrong-import-position

COLUMNS = (
    "controller", "procedure", "apparatus", "method", "criterion", "status", "difficulty",
    "difficulty_lo", "difficulty_hi", "natural_value", "natural_lo", "natural_hi",
    "natural_unit", "midpoint", "width", "width_lo", "width_hi", "width_natural", "slope",
    "slope_lo", "slope_hi", "lapse", "lapse_lo", "lapse_hi", "trials", "successes", "levels",
    "tested_min", "tested_max", "deviance", "deviance_df", "deviance_p", "bootstrap", "seed",
    "note", "response")
# response is last, so that the columns of a file written before it keep
# their places.
RESPONSES = ("success", "go")
BOOTSTRAP = 1000
SEED = 0
CSV_NAME, PLOT_NAME = "thresholds.csv", "thresholds.png"
MARKERS = {0.5: "o", 2.0 / 3.0: "D"}


class NaturalScale:
  """Difficulty -> natural unit, from one group's rows (linear between levels)."""

  def __init__(self, rows):
    pairs = {}
    for r in rows:
      if math.isfinite(r["natural_value"]):
        pairs.setdefault(round(r["difficulty"], 9), []).append(r["natural_value"])
    self.unit = next((r["natural_unit"] for r in rows if r["natural_unit"]), "")
    self.quantity = geometry.NATURAL_QUANTITY.get(rows[0]["apparatus"], ("difficulty",))[0]
    self._d = np.array(sorted(pairs), float)
    self._v = np.array([np.mean(pairs[d]) for d in sorted(pairs)], float)
    self.per_difficulty = math.nan  # the map's slope, if it is linear
    if self._d.size >= 2:
      slope, offset = np.polyfit(self._d, self._v, 1)
      tolerance = 1e-6 * np.ptp(self._v) + 1e-12
      if np.allclose(offset + slope * self._d, self._v, rtol=0, atol=tolerance):
        self.per_difficulty = float(slope)

  @property
  def lowest(self):
    return float(self._d[0]) if self._d.size else math.nan

  def __call__(self, d):
    if not math.isfinite(d):
      if math.isnan(d) or self._d.size < 2:
        return math.nan
      rising = self._v[-1] >= self._v[0]
      return d if rising else -d
    if self._d.size == 0 or not self._d[0] - 1e-9 <= d <= self._d[-1] + 1e-9:
      return math.nan
    return float(np.interp(d, self._d, self._v))

  def interval(self, lo, hi):
    values = sorted((self(lo), self(hi)), key=lambda v: (math.isnan(v), v))
    return values[0], values[1]


def group(rows):
  """{(controller, procedure): rows}, sorted."""
  groups = {}
  for r in rows:
    groups.setdefault((r["controller"], r["procedure"]), []).append(r)
  return dict(sorted(groups.items()))


def _note(*notes):
  """Notes joined by '; ', each sentence once: an unfitted analysis gives its
  thresholds its own note, which would otherwise be said twice."""
  sentences = [s for n in notes if n for s in n.split("; ")]
  return "; ".join(dict.fromkeys(sentences))


def response_of(row):
  """A thresholds.csv row's response; 'success' in a file written before
  the column existed (or a cell left empty)."""
  return row.get("response") or "success"


def analyse_group(rows, bootstrap=BOOTSTRAP, seed=SEED):
  """(Analysis, RuleResult, NaturalScale, table rows, go Analysis) of one
  controller on one procedure; the go Analysis is None (and there are no go
  rows) when no trial was refused."""
  controller, procedure = rows[0]["controller"], rows[0]["procedure"]
  scale = NaturalScale(rows)
  # 32-bit words, as the shipped thresholds were seeded.
  entropy = (seed, procedures.stable_word(controller, 32), procedures.stable_word(procedure, 32))
  analysis, rule, common, out = _response_rows(
      rows, "success", [r["outcome"] == "success" for r in rows], entropy, scale, bootstrap)
  if quest.is_quest(procedure):
    out.extend(_quest_rows(rows, common, scale))
  went = [outcomes.is_go(r["outcome"]) for r in rows]
  go = None
  if not all(went):
    # Its own bootstrap stream: the success fit's draws stay what they were.
    go, _, _, go_rows = _response_rows(
        rows, "go", went, entropy + (procedures.stable_word("go", 32),), scale, bootstrap)
    out.extend(go_rows)
  return analysis, rule, scale, out, go


def _response_rows(rows, response, flags, entropy, scale, bootstrap):
  """(Analysis, RuleResult, the cells all its rows share, table rows) of one
  response: `flags` says which trials count as it (success, or go)."""
  controller, procedure = rows[0]["controller"], rows[0]["procedure"]
  counts = psychometric.Counts.from_trials([r["difficulty"] for r in rows], flags)
  analysis = psychometric.analyse(counts, bootstrap=bootstrap, seed=entropy)
  increment = None
  if staircase.is_staircase(procedure) and counts.num_levels >= 2:
    increment = float(np.min(np.diff(counts.difficulty)))
  rule = psychometric.rule_threshold(counts, increment=increment)
  lo_d, hi_d = counts.tested_range
  common = dict(
      controller=controller, procedure=procedure, apparatus=rows[0]["apparatus"],
      natural_unit=scale.unit, trials=counts.num_trials, successes=counts.num_successes,
      levels=counts.num_levels, tested_min=lo_d, tested_max=hi_d,
      seed=" ".join(str(s) for s in entropy), response=response)
  out = []
  fitted = analysis.params is not None
  for threshold in analysis.thresholds:
    natural_lo, natural_hi = scale.interval(threshold.lo, threshold.hi)
    row = dict(common, method="fit", criterion=threshold.criterion, status=threshold.status,
               difficulty=threshold.difficulty, difficulty_lo=threshold.lo,
               difficulty_hi=threshold.hi, natural_value=scale(threshold.difficulty),
               natural_lo=natural_lo, natural_hi=natural_hi,
               note=_note(threshold.note, analysis.note))
    if fitted:
      row.update(
          midpoint=analysis.params.midpoint, width=analysis.width.estimate,
          width_lo=analysis.width.lo, width_hi=analysis.width.hi,
          width_natural=analysis.width.estimate * abs(scale.per_difficulty),
          slope=analysis.slope.estimate, slope_lo=analysis.slope.lo,
          slope_hi=analysis.slope.hi, lapse=analysis.lapse.estimate,
          lapse_lo=analysis.lapse.lo, lapse_hi=analysis.lapse.hi, deviance=analysis.deviance,
          deviance_df=analysis.deviance_df, deviance_p=analysis.deviance_p,
          bootstrap=analysis.bootstrap)
    out.append(row)
  out.append(dict(common, method="rule", criterion=2.0 / 3.0, status=rule.status,
                  difficulty=rule.difficulty, natural_value=scale(rule.difficulty),
                  note=rule.note))
  return analysis, rule, common, out


def _quest_rows(rows, common, scale):
  """The 'quest' rows of one QUEST+ run: its posterior's thresholds."""
  try:
    found = quest.analyse([r["difficulty"] for r in rows],
                          [r["outcome"] == "success" for r in rows])
  except ImportError as error:  # an optional package: the other rows still stand
    return [dict(common, method="quest", criterion=p, status="no_fit", note=str(error))
            for p in psychometric.CRITERIA]
  out = []
  for threshold in found.thresholds:
    natural_lo, natural_hi = sorted((_natural(scale, threshold.lo),
                                     _natural(scale, threshold.hi)),
                                    key=lambda v: (math.isnan(v), v))
    out.append(dict(common, method="quest", criterion=threshold.criterion,
                    status=threshold.status, difficulty=threshold.difficulty,
                    difficulty_lo=threshold.lo, difficulty_hi=threshold.hi,
                    natural_value=_natural(scale, threshold.difficulty), natural_lo=natural_lo,
                    natural_hi=natural_hi, midpoint=found.midpoint, width=found.width,
                    width_natural=found.width * abs(scale.per_difficulty),
                    lapse=found.lapse, note=threshold.note))
  return out


def _natural(scale, d):
  """scale(d), carried along a linear map past the tested levels: QUEST+'s
  posterior places thresholds anywhere on the grid, tested or not."""
  value = scale(d)
  if math.isnan(value) and math.isfinite(d) and math.isfinite(scale.per_difficulty):
    value = scale(scale.lowest) + scale.per_difficulty * (d - scale.lowest)
  return value


# --- The plot. -------------------------------------------------------------------

def _draw_thresholds(ax, entries, rows, styles):
  """Bottom panel: one line per controller, at its row of `rows` (the same in
  every panel, so that the first panel's names serve them all): the fit's
  50 % (circle) and 67 % (diamond) with intervals, the lab's rule (cross)."""
  for name, analysis, rule in entries:
    y, colour = rows[name], styles[name].colour
    if rule.status == "met":
      ax.plot(rule.difficulty, y, "x", color=colour, ms=7, mew=1.5)
    for k, threshold in enumerate(analysis.thresholds):
      offset = y + (k - 0.5) * 0.3
      marker = MARKERS.get(threshold.criterion, "s")
      if math.isfinite(threshold.lo) or math.isfinite(threshold.hi):
        lo = threshold.lo if math.isfinite(threshold.lo) else -0.05
        hi = threshold.hi if math.isfinite(threshold.hi) else 1.05
        ax.plot([lo, hi], [offset, offset], color=colour, lw=1.5)
      if threshold.status == "ok":
        ax.plot(threshold.difficulty, offset, marker, color=colour, ms=6)
      else:
        where = {"above_range": 1.0, "below_range": 0.0}.get(threshold.status)
        text = {"above_range": "beyond hardest >", "below_range": "< below easiest"}.get(
            threshold.status, threshold.status)
        ax.text(0.5 if where is None else where, offset, f" {text} ", fontsize=6,
                va="center", ha={1.0: "right", 0.0: "left"}.get(where, "center"),
                color=colour)
  ax.set_ylim(len(rows) - 0.3, -0.7)  # the first controller on top, as in the legend
  ax.set_xlabel("difficulty (o 50 %, D 67 % fitted, 95 % CI; x 67 % rule)", fontsize=8)


def _name_rows(ax, rows, styles):
  """The controllers' full names as the y labels, each in its colour."""
  ax.set_yticks(list(rows.values()))
  ax.set_yticklabels(list(rows), fontsize=8)
  for label, name in zip(ax.get_yticklabels(), rows):
    label.set_color(styles[name].colour)


def _procedure_order(names):
  """Procedures as the study's figure orders its columns (slopes, drop-offs,
  gaps, bridges; each sweep before its QUEST+ and staircase), others after, sorted."""
  def key(name):
    suffix = next((s for s in (quest.SUFFIX, staircase.SUFFIX) if name.endswith(s)), "")
    base = name[:len(name) - len(suffix)]
    known = base in procedures.NAMES
    return (not known, procedures.NAMES.index(base) if known else 0, base, suffix)
  return sorted(names, key=key)


def _natural_axis(ax, scale):
  """The apparatus's unit on a top axis, where the map is linear."""
  if not math.isfinite(scale.per_difficulty):
    return
  slope = scale.per_difficulty
  styles_lib.natural_top_axis(ax, slope, scale(scale.lowest) - slope * scale.lowest,
                              f"{scale.quantity} ({scale.unit})")


def _draw_rates(ax, entries, styles):
  """Top panel: observed rates (Wilson bars, marker area by trials) in each
  controller's marker, under its fitted function in its line style."""
  for name, analysis, _ in entries:
    style, counts = styles[name], analysis.counts
    for d, n, k in zip(counts.difficulty, counts.trials, counts.successes):
      lo, hi = measures.wilson_interval(int(k), int(n))
      ax.plot([d, d], [lo, hi], color=style.colour, alpha=0.3, lw=1)
    ax.scatter(counts.difficulty, np.asarray(counts.successes) / np.asarray(counts.trials),
               s=6 + 3 * np.asarray(counts.trials), color=style.colour, marker=style.marker,
               alpha=0.6, edgecolors="none", label=name)
    if analysis.params is not None:
      d = np.linspace(counts.tested_range[0], counts.tested_range[1], 200)
      ax.plot(d, analysis.params.success(d), lw=1.6, **style.line())
  for p in (0.5, 2.0 / 3.0):
    ax.axhline(p, color="0.6", lw=0.8, ls=":")


def _draw_go(ax, gos, styles):
  """Top panel, where controllers refused: observed go rates (hollow
  markers) under their go fits (dotted), in each controller's colour."""
  for name, go in gos:
    style, counts = styles[name], go.counts
    ax.scatter(counts.difficulty, np.asarray(counts.successes) / np.asarray(counts.trials),
               s=6 + 3 * np.asarray(counts.trials), marker=style.marker, facecolors="none",
               edgecolors=style.colour, alpha=0.8, lw=1)
    if go.params is not None:
      d = np.linspace(counts.tested_range[0], counts.tested_range[1], 200)
      ax.plot(d, go.params.success(d), lw=1.2, color=style.colour, ls=":")


def draw(path, results):
  """Writes the PNG of `results` {(controller, procedure): (Analysis, RuleResult,
  NaturalScale, go Analysis or None)}: a column per procedure, every
  controller in its protocols.analysis.styles colour, line style and marker, named in
  full; go rates only where there is a go Analysis (something was refused)."""
  procedure_names = _procedure_order({p for _, p in results})
  controller_names = styles_lib.order(c for c, _ in results)
  styles = styles_lib.assign(controller_names)
  rows = {n: i for i, n in enumerate(controller_names)}
  refused = any(v[3] is not None for v in results.values())
  rate_label = "success rate (hollow, dotted: go rate)" if refused else "success rate"
  width = max(8.0, 4.2 * len(procedure_names))
  # The lower panels need a line of height per controller.
  figure, axes = plt.subplots(
      2, len(procedure_names), squeeze=False, sharey="row", layout="constrained",
      figsize=(width, 5.5 + 0.22 * len(controller_names)),
      gridspec_kw=dict(height_ratios=(4.5, 1.0 + 0.22 * len(controller_names))))
  for j, procedure in enumerate(procedure_names):
    top, bottom = axes[0, j], axes[1, j]
    entries = [(c,) + results[(c, procedure)][:2] for c in controller_names
               if (c, procedure) in results]
    _draw_rates(top, entries, styles)
    _draw_go(top, [(c, results[(c, procedure)][3]) for c, _, _ in entries
                   if results[(c, procedure)][3] is not None], styles)
    top.set_title(procedure, pad=26)
    _natural_axis(top, next(v[2] for k, v in results.items() if k[1] == procedure))
    top.set_ylim(-0.03, 1.03)
    top.set_xlim(-0.02, 1.02)
    top.grid(alpha=0.3)
    top.set_ylabel(rate_label if j == 0 else "")
    _draw_thresholds(bottom, entries, rows, styles)
    bottom.set_xlim(-0.02, 1.02)
    bottom.grid(alpha=0.3, axis="x")
  _name_rows(axes[1, 0], rows, styles)
  figure.legend(styles_lib.handles(styles, controller_names, marker=True), controller_names,
                loc="outside lower center", frameon=False, fontsize=11,
                ncol=styles_lib.legend_columns(controller_names, width, 11))
  plotting.save_figure(figure, path, dpi=130)
  plt.close(figure)


# --- The command. -------------------------------------------------------------------

def analyse_directory(results_dir, out=None, bootstrap=BOOTSTRAP, seed=SEED):
  """Analyses results_dir/trials.csv; returns (csv path, png path, table rows).

  Raises:
    ValueError: if there is no trials.csv or it has no rows.
  """
  path = pack.trials_table(results_dir)
  if not os.path.exists(path):
    raise ValueError(f"no trials.csv in {results_dir}")
  rows = tables.read_trials(path)
  if not rows:
    raise ValueError(f"{path} has no trials")
  out = out or results_dir
  os.makedirs(out, exist_ok=True)
  table, results = [], {}
  for key, members in group(rows).items():
    analysis, rule, scale, lines, go = analyse_group(members, bootstrap, seed)
    results[key] = analysis, rule, scale, go
    table.extend(lines)
  csv_path, png_path = os.path.join(out, CSV_NAME), os.path.join(out, PLOT_NAME)
  tables.write_table(csv_path, COLUMNS, table)
  draw(png_path, results)
  return csv_path, png_path, table


def summary(table):
  """A short text table of the thresholds."""
  lines = [f"{'controller':<18} {'procedure':<18} {'method':<6} {'response':<8} {'crit':>4} "
           f"{'status':<12} {'difficulty [95% CI]':<26} natural"]
  for r in table:
    d = r.get("difficulty", math.nan)
    interval = ""
    if r["method"] in ("fit", "quest") and not math.isnan(r.get("difficulty_lo", math.nan)):
      interval = f" [{r['difficulty_lo']:.3f}, {r['difficulty_hi']:.3f}]"
    estimate = f"{d:.3f}" if math.isfinite(d) else "-"
    natural = r.get("natural_value", math.nan)
    natural = f"{natural:.3g} {r['natural_unit']}" if math.isfinite(natural) else "-"
    lines.append(f"{r['controller'][:18]:<18} {r['procedure'][:18]:<18} {r['method']:<6} "
                 f"{response_of(r):<8} {100 * r['criterion']:>3.0f}% {r['status']:<12} "
                 f"{estimate + interval:<26} {natural}")
  return "\n".join(lines)


def main(argv=None):
  parser = argparse.ArgumentParser(prog="python -m protocols.analyze",
                                   description=__doc__.split("\n")[0])
  parser.add_argument("results", help="a results directory with trials.csv")
  parser.add_argument("--out", help="where to write thresholds.csv / .png (default: results)")
  parser.add_argument("--bootstrap", type=int, default=BOOTSTRAP,
                      help=f"parametric-bootstrap data sets per fit (default {BOOTSTRAP})")
  parser.add_argument("--seed", type=int, default=SEED)
  args = parser.parse_args(argv)
  if args.bootstrap < 1:
    parser.error("--bootstrap must be at least 1")
  try:
    csv_path, png_path, table = analyse_directory(args.results, args.out, args.bootstrap,
                                                  args.seed)
  except ValueError as error:
    parser.exit(2, f"protocols.analyze: {error}\n")
  print(summary(table))
  print(csv_path)
  print(png_path)
  return 0


if __name__ == "__main__":
  sys.exit(main())
