"""The physics-free stand-in: the study's maps and its scripted failures."""
import pytest

from protocols import controllers, fake_world, procedures, trial


def test_study_apparatus_maps():
  assert fake_world.study_apparatus("slope", 0.5).natural_value == pytest.approx(45.0)
  assert fake_world.study_apparatus("dropoff", 0.4).natural_value == pytest.approx(0.6)
  assert fake_world.study_apparatus("gap", 0.3).natural_value == pytest.approx(0.3)
  assert fake_world.study_apparatus("bridge", 1.0).natural_value == pytest.approx(0.02)


@pytest.mark.parametrize("name", procedures.NAMES)
def test_easy_succeeds_and_hard_falls(name):
  procedure = procedures.get(name, levels=2, trials=3)
  for level, expected in ((0, "success"), (1, "fall")):
    scene = fake_world.make_scene(procedure, level)
    outcomes = {trial.run_trial(scene, controllers.ZeroController(), s, procedure).ending.outcome
                for s in procedure.level_trials(level)}
    assert outcomes == {expected}
