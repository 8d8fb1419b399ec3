"""tools/selection_figures.py: quick figures of checkpoints on selection seeds."""
import importlib.util
import pathlib

import pytest

from test_evaluate import Zero  # holds the standing offsets: it falls in about a second

ROOT = pathlib.Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location('selection_figures',
                                               ROOT / 'tools' / 'selection_figures.py')
selection_figures = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(selection_figures)


def test_a_controller_that_falls_falls_in_every_condition():
  figures = selection_figures.selection_figures(Zero(), straight=1, turns=1, seed=1000)
  assert set(figures) == {"straight", "turn +0.3", "turn -0.3"}
  assert figures["straight"]["fall_rate"] == 1.0
  for turn in ("turn +0.3", "turn -0.3"):
    assert figures[turn]["fall_rate"] == 1.0 and figures[turn]["mean_seconds"] < 2.0


@pytest.mark.slow
def test_the_shipped_walker_does_not_fall_at_the_test_command(capsys):
  selection_figures.main([str(ROOT / 'controllers' / 'blind'), '--straight', '1', '--turns', '1'])
  line = capsys.readouterr().out.strip()
  assert '"controller"' in line and '"straight"' in line
  import json
  figures = json.loads(line)
  assert figures["straight"]["fall_rate"] == 0.0
  assert 0.6 < figures["straight"]["forward_speed"] < 1.0
  with pytest.raises(SystemExit):
    selection_figures.main([str(ROOT / 'controllers' / 'blind'), '--straight', '0'])
