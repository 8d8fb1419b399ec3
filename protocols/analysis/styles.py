"""Which colour, line style and marker each curve gets, for every figure.

One definition, so that a controller keeps its look from figure to figure
(visual_multi is brown in the study's figure and in the thresholds). The
study's controllers have fixed styles, all of them with different colours.
Any other name gets the first palette colour that nobody in the figure
holds yet. When the palette runs out, colours come round again with the
next line style, so no two curves in one figure are drawn alike.

  styles.assign(names)   -> {name: Style}
  styles.order(names)    -> the study's controllers first, in the study's order
  styles.handles(...)    -> legend handles that show colour, line style and marker
  styles.legend_columns(...) -> how many full names fit side by side
  styles.natural_top_axis(...) -> the apparatus's own unit on a top axis
"""
import dataclasses

import matplotlib.lines
import numpy as np

# Distinct colours, handed out in this order: matplotlib's tab10 with black
# in front (the reference controller) and a dark blue at the end, which is
# apart from tab10's blue in lightness as well as hue.
PALETTE = ("#000000", "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
           "#e377c2", "#7f7f7f", "#bcbd22", "#17becf", "#0b1f6b")
LINESTYLES = ("-", "--", "-.", ":")
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*", "<", ">", "h", "p")
# Confidence bands laid over each other stay readable for this many curves;
# beyond it figures draw the lines alone.
BAND_LIMIT = 4


@dataclasses.dataclass(frozen=True)
class Style:
  colour: str
  linestyle: str = "-"
  marker: str = "o"

  def line(self):
    """Keyword arguments for Axes.plot."""
    return dict(color=self.colour, linestyle=self.linestyle)


# The study's controllers, in the order its tables list them. The visual ones
# keep the colours the study's figure gave them before this table existed
# (docs/results.md calls visual_combined's line gray); the blind base every
# other is measured against is black; the beyond-the-study variants
# (relaxed, command offset) are dashed so that they read as variants.
KNOWN = {
    "framework_blind": Style(PALETTE[0], "-", "o"),
    "blind": Style(PALETTE[1], "-", "s"),
    "visual_single_slopes": Style(PALETTE[2], "-", "^"),
    "visual_single_dropoffs": Style(PALETTE[3], "-", "D"),
    "visual_single_gaps": Style(PALETTE[4], "-", "v"),
    "visual_single_bridges": Style(PALETTE[5], "-", "P"),
    "visual_multi": Style(PALETTE[6], "-", "X"),
    "visual_standard": Style(PALETTE[7], "-", "*"),
    "visual_combined": Style(PALETTE[8], "-", "<"),
    "visual_multi_relaxed": Style(PALETTE[9], "--", ">"),
    "visual_single_gaps_offset": Style(PALETTE[10], "--", "h"),
    "visual_single_dropoffs_offset": Style(PALETTE[11], "--", "p"),
}


def order(names):
  """The names, once each: the study's controllers in KNOWN's order, then the
  others sorted (a legend in the order the results page reads them)."""
  names = set(names)
  return [n for n in KNOWN if n in names] + sorted(names - set(KNOWN))


def _candidates(rounds):
  """Styles for names outside KNOWN, in the order they are handed out: every
  colour with a solid line first, then every colour dashed, and so on; the
  marker moves on with each round of line styles."""
  for round_index in range(rounds):
    for linestyle in LINESTYLES:
      for i, colour in enumerate(PALETTE):
        yield Style(colour, linestyle, MARKERS[(i + round_index) % len(MARKERS)])


def _rank(style, taken):
  """How bad a candidate is for a figure whose curves hold `taken`: 0 a colour
  nobody holds, 1 a (colour, line style) pair nobody holds, 2 only a new
  marker, None already drawn exactly so."""
  if style in taken:
    return None
  if style.colour not in {t.colour for t in taken}:
    return 0
  return 1 if (style.colour, style.linestyle) not in {(t.colour, t.linestyle)
                                                     for t in taken} else 2


def assign(names):
  """{name: Style} for one figure's curves, in the given order.

  The study's controllers get their KNOWN style; every other name the first
  candidate of the best rank (_rank): a colour no curve of the figure holds,
  else an unused (colour, line style) pair, else an unused marker. So n
  curves have n different colours up to len(PALETTE), and n different
  (colour, line style) pairs up to len(PALETTE) * len(LINESTYLES).
  """
  names = list(dict.fromkeys(names))
  chosen = {n: KNOWN[n] for n in names if n in KNOWN}
  taken = set(chosen.values())
  # Enough rounds of markers for every name to find a style of its own.
  rounds = 1 + len(names) // (len(PALETTE) * len(LINESTYLES))
  for name in (n for n in names if n not in chosen):
    ranked = [(r, i, s) for i, s in enumerate(_candidates(rounds))
              if (r := _rank(s, taken)) is not None]
    if not ranked:  # markers come round again after len(MARKERS) rounds
      raise ValueError(f"{len(names)} curves are more than one figure can tell apart")
    chosen[name] = min(ranked)[2]
    taken.add(chosen[name])
  return {n: chosen[n] for n in names}


def handles(styles, names, marker=False, lw=2.0):
  """Legend handles for `names`, each showing its line style (and marker)."""
  return [matplotlib.lines.Line2D([], [], lw=lw, marker=styles[n].marker if marker else None,
                                  ms=6, **styles[n].line()) for n in names]


def legend_columns(names, width_in, fontsize=10.0):
  """How many legend entries of these full names fit side by side in
  width_in inches (a character is about 0.6 em; the handle and padding about
  0.9 inch)."""
  longest = max((len(n) for n in names), default=1)
  per_entry = 0.6 * fontsize / 72.0 * longest + 0.9
  return max(1, min(len(names), int(width_in // per_entry)))


def natural_top_axis(ax, slope, offset, label):
  """The apparatus's own unit (value = offset + slope x difficulty) on a top
  axis; nothing where the map is flat or undefined."""
  if not (np.isfinite(slope) and np.isfinite(offset)) or abs(slope) < 1e-12:
    return
  top = ax.secondary_xaxis("top", functions=(lambda x: offset + slope * x,
                                             lambda v: (v - offset) / slope))
  top.set_xlabel(label, fontsize=8)
  top.tick_params(labelsize=7)
