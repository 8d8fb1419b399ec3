"""One controller -> (colour, line style, marker) assignment for every figure."""
import pytest

from protocols.analysis import styles


def _pairs(assigned):
  return [(s.colour, s.linestyle) for s in assigned.values()]


@pytest.mark.parametrize("n", [1, 4, 11, 12, 13, 30, len(styles.PALETTE) * len(styles.LINESTYLES)])
def test_n_controllers_get_n_distinct_colour_and_line_style_pairs(n):
  names = [f"controller_{i}" for i in range(n)]
  assigned = styles.assign(names)
  assert list(assigned) == names
  assert len(set(_pairs(assigned))) == n
  # No colour twice while the palette lasts; after it, the line style tells.
  colours = [s.colour for s in assigned.values()]
  assert len(set(colours)) == min(n, len(styles.PALETTE))
  assert all(s.linestyle == "-" for s in list(assigned.values())[:len(styles.PALETTE)])


def test_beyond_every_pair_the_marker_still_tells_them_apart():
  n = len(styles.PALETTE) * len(styles.LINESTYLES) + 5
  assigned = styles.assign([f"c{i}" for i in range(n)])
  assert len(set(assigned.values())) == n


def test_the_study_controllers_keep_their_style_in_any_company():
  assert len({s.colour for s in styles.KNOWN.values()}) == len(styles.KNOWN)
  alone = styles.assign(["visual_multi"])
  crowd = styles.assign(["framework_blind", "a", "b", "visual_multi", "blind"])
  assert alone["visual_multi"] == crowd["visual_multi"] == styles.KNOWN["visual_multi"]
  # The others take colours nobody in this figure holds.
  colours = [s.colour for s in crowd.values()]
  assert len(set(colours)) == len(colours)


def test_all_twelve_study_controllers_and_a_newcomer_have_different_colours():
  names = list(styles.KNOWN) + ["scripted:zero"]
  assigned = styles.assign(names)
  # The palette is spent: the newcomer shares a colour, never its line style.
  assert len(set(_pairs(assigned))) == len(names)
  assert len({s.colour for s in assigned.values()}) == len(styles.PALETTE)


def test_the_order_puts_the_study_first():
  assert styles.order(["zeta", "visual_multi", "alpha", "framework_blind", "alpha"]) == [
      "framework_blind", "visual_multi", "alpha", "zeta"]


def test_legend_columns_fit_the_longest_full_name():
  study = ["visual_single_dropoffs"] * 8  # 22 characters: 3.1 inches at 12 pt
  assert styles.legend_columns(study, 14.0, 12) == 4
  assert styles.legend_columns(["visual_single_dropoffs_offset"] * 8, 14.0, 12) == 3
  assert styles.legend_columns(study, 3.0, 12) == 1
  assert styles.legend_columns(["a", "b"], 14.0) == 2


def test_the_natural_unit_goes_on_a_top_axis_only_where_the_map_is_linear():
  import matplotlib  # pylint: disable=import-outside-toplevel
  matplotlib.use("Agg")
  import matplotlib.pyplot as plt  # pylint: disable=import-outside-toplevel
  figure, (linear, flat) = plt.subplots(1, 2)
  styles.natural_top_axis(linear, 90.0, 0.0, "slope angle (deg)")
  styles.natural_top_axis(flat, 0.0, 1.0, "nothing")
  styles.natural_top_axis(flat, float("nan"), 0.0, "nothing")
  (top,) = linear.child_axes
  assert top.get_xlabel() == "slope angle (deg)" and not flat.child_axes
  linear.set_xlim(0, 1)
  figure.canvas.draw()
  assert top.get_xlim() == pytest.approx((0.0, 90.0))
  plt.close(figure)
