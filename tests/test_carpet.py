"""Gait carpets from footfalls.csv: which touchdowns, the outline, the picture."""
import os

import matplotlib.colors
import numpy as np
import pytest

from protocols.watching import carpet
from protocols.trials import controllers, procedures
from protocols.trials import sweep

NEAR = 3.5


def _footfall(trial, index, foot, x, y, step, initial=False, surface="approach",
              apparatus="gap", margin=None, level=0):
  """A footfalls.csv row as read back (strings); the toe 6 cm ahead of the centre."""
  toe = x + 0.06
  return dict(procedure="gaps", apparatus=apparatus, levels="3", level_index=str(level),
              difficulty="0.5", controller="c", trial_index=str(trial),
              footfall_index=str(index), foot=foot, initial="1" if initial else "0",
              touchdown_time=repr(0.4 * index), liftoff_time="", x=repr(x), y=repr(y),
              z="0.0", toe_x=repr(toe), toe_to_near_edge=repr(toe - NEAR),
              walkway_margin="" if margin is None else repr(margin), surface=surface,
              label="", steps_from_edge="" if step is None else str(step))


def _trial(index, initial_steps):
  """Standing contacts, then steps from -4 up to +2, alternating feet."""
  rows = [_footfall(index, 0, "left", 0.0, 0.1, initial_steps[0], initial=True),
          _footfall(index, 1, "right", 0.0, -0.1, initial_steps[1], initial=True)]
  for i, step in enumerate((-4, -3, -2, -1, 1, 2, 3)):
    x = NEAR - 1.0 + 0.3 * i
    rows.append(_footfall(index, i + 2, ("left", "right")[i % 2], x, (0.1, -0.1)[i % 2], step,
                          surface="approach" if step < 0 else "pit"))
  return rows


def test_the_window_around_the_edge_is_selected_without_the_standing_contacts():
  rows = _trial(0, (-6, -5)) + _trial(1, (None, None))
  points = carpet.touchdowns(rows, before=2, after=1)
  assert [(p.trial_index, p.step, p.foot) for p in points] == [
      (0, -2, "left"), (0, -1, "right"), (0, 1, "left"),
      (1, -2, "left"), (1, -1, "right"), (1, 1, "left")]
  first = points[0]
  assert (first.x, first.y, first.toe_x, first.surface) == (
      pytest.approx(NEAR - 0.4), 0.1, pytest.approx(NEAR - 0.34), "approach")
  assert points[2].surface == "pit"
  one = carpet.touchdowns(rows, trial_index=1, before=4, after=3)
  assert [p.step for p in one] == [-4, -3, -2, -1, 1, 2, 3]
  assert carpet.touchdowns(rows, before=6, after=0)[0].step == -4  # initial ones left out
  with pytest.raises(ValueError, match="trial 5 has no footfalls"):
    carpet.touchdowns(rows, trial_index=5)
  with pytest.raises(ValueError, match="must not be negative"):
    carpet.touchdowns(rows, before=-1)


def test_the_outline_comes_from_the_tables():
  gap = carpet.outline(_trial(0, (None, None)), [{"natural_value": "0.5"}])
  assert (gap.kind, gap.near_edge_x, gap.far_edge_x, gap.walkway_y) == (
      "gap", pytest.approx(NEAR), pytest.approx(NEAR + 0.5), None)
  assert carpet.outline(_trial(0, (None, None))).far_edge_x is None  # no trials.csv row
  drop = carpet.outline([_footfall(0, 0, "left", 3.0, 0.0, -1, apparatus="dropoff")])
  assert drop.far_edge_x == pytest.approx(drop.near_edge_x)
  # A walkway from y = -0.2 to 0.3: margins are distances to the nearer edge.
  lo, hi = -0.2, 0.3
  feet = [(0.25, "left"), (-0.1, "right"), (0.0, "left")]
  bridge = [_footfall(0, i, foot, 3.6, y, 1, surface="obstacle", apparatus="bridge",
                      margin=min(y - lo, hi - y)) for i, (y, foot) in enumerate(feet)]
  assert carpet.outline(bridge).walkway_y == (pytest.approx(lo), pytest.approx(hi))
  with pytest.raises(ValueError, match="no footfalls"):
    carpet.outline([])


def test_rows_are_picked_by_procedure_controller_and_level():
  rows = _trial(0, (None, None)) + [_footfall(0, 0, "left", 0.0, 0.0, None, level=1)]
  assert len(carpet.level_rows(rows, "gaps", "c", 1)) == 1
  with pytest.raises(ValueError, match=r"controller 'blind'; there are \['c'\]"):
    carpet.level_rows(rows, "gaps", "blind", 0)
  with pytest.raises(ValueError, match="at level 2"):
    carpet.level_rows(rows, "gaps", "c", 2)
  other_size = dict(rows[0], levels="11")
  with pytest.raises(ValueError, match=r"run at \[3, 11\] levels"):
    carpet.level_rows(rows + [other_size], "gaps", "c", 0)


@pytest.mark.slow
def test_a_carpet_is_drawn_from_a_results_directory(tmp_path):
  out = str(tmp_path)
  sweep.run([procedures.get("bridges", levels=3, trials=3)], controllers.resolve(["scripted:zero"]),
            out, 1, "protocols.trials.fake_world:make_scene", progress=False)
  level = os.path.join(out, "level.png")
  points = carpet.carpet(out, "bridges", "scripted:zero", 1, level)
  assert {p.trial_index for p in points} == {0, 1, 2}
  assert {p.foot for p in points} == {"left", "right"}
  with open(level, "rb") as f:
    assert f.read(8) == b"\x89PNG\r\n\x1a\n"
  one = os.path.join(out, "one.png")
  assert carpet.main([out, "--procedure", "bridges", "--controller", "scripted:zero",
                      "--level", "1", "--trial", "2", "--out", one]) == 0
  assert os.path.getsize(one) > 5000
  with pytest.raises(SystemExit) as exit_info:
    carpet.main([out, "--procedure", "gaps", "--controller", "scripted:zero", "--level", "1",
                 "--out", one])
  assert exit_info.value.code == 2


def _rgb(colour):
  return np.array(matplotlib.colors.to_rgb(colour)) * 255


def test_the_apparatus_lines_do_not_take_the_feet_colours(tmp_path, monkeypatch):
  rows = _trial(0, (None, None))
  kept = []
  monkeypatch.setattr(carpet.plt, "close", kept.append)
  carpet.draw(str(tmp_path / "c.png"), carpet.touchdowns(rows),
              carpet.outline(rows, [{"natural_value": "0.5"}]))
  monkeypatch.undo()
  ax = kept[0].axes[0]
  edges = {line.get_label(): line.get_color() for line in ax.get_lines()
           if line.get_label() in ("near edge", "far edge")}
  assert set(edges) == {"near edge", "far edge"}
  colours = list(edges.values()) + list(carpet.FEET_COLOURS.values())
  # Far apart in RGB (0-255), not only different strings: the red near edge
  # (178, 34, 34) was 36 from the right foot's red.
  for i, a in enumerate(colours):
    for b in colours[i + 1:]:
      assert np.linalg.norm(_rgb(a) - _rgb(b)) > 100, (a, b)
  carpet.plt.close("all")
