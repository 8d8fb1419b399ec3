"""tools/results_tables.py: the results page's tables from trials.csv alone."""
import importlib.util
import pathlib

import numpy as np

from protocols.trials import controllers, procedures, tables
from protocols.trials import sweep

ROOT = pathlib.Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("results_tables", ROOT / "tools" / "results_tables.py")
results_tables = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(results_tables)


def test_one_row_per_controller_and_band_with_the_success_of_its_trials(tmp_path):
  gaps = procedures.get("gaps", levels=5, trials=2)
  sweep.run([gaps], controllers.resolve(["scripted:zero"]), str(tmp_path), workers=1,
            backend="protocols.trials.fake_world:make_scene", progress=False)
  rows = tables.read_trials(str(tmp_path / "trials.csv"))
  text = results_tables.table(rows, "gaps", 5, np.random.default_rng(0))
  lines = text.splitlines()
  assert lines[0].startswith("| controller | difficulty (m) | trials | success")
  body = lines[2:]
  assert len(body) == 5 and all(line.startswith("| scripted:zero | ") for line in body)
  for band, line in enumerate(body):
    members = [r for r in rows if min(int(r["difficulty"] * 5), 4) == band]
    successes = sum(r["outcome"] == "success" for r in members)
    cells = [c.strip() for c in line.split("|")]
    assert int(cells[3]) == len(members)
    assert cells[4].startswith(f"{100 * successes / len(members):.0f} [")


def _row(controller, level, outcome):
  return dict(procedure="gaps", levels=3, level_index=level, controller=controller,
              outcome=outcome, natural_value=0.1 * level, natural_unit="m")


def test_others_are_pooled_where_the_base_crosses_under_half():
  rows = ([_row("base", 0, "success")] * 2 + [_row("base", 1, "success"), _row("base", 1, "fall")]
          + [_row("base", 2, "fall")] * 2
          + [_row("visual", 0, "fall"), _row("visual", 1, "success"), _row("visual", 1, "fall")]
          + [_row("visual", 2, "success"), _row("visual", 2, "fall")])
  rates, hard = results_tables.pooled_where_base_fails(rows, "gaps", "base")
  # Level 1 is exactly half (not under), level 2 under: only level 2 counts.
  assert hard == [(3, 2)]
  assert (rates["base"].successes, rates["base"].trials) == (0, 2)
  assert (rates["visual"].successes, rates["visual"].trials) == (1, 2)
  assert "| visual | 1 | 2 | 50 [" in results_tables.comparison(rows, "gaps", "base")
