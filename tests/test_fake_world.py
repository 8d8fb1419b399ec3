"""The physics-free stand-in: the study's maps and its scripted failures."""
import pytest

from protocols.trials import controllers, fake_world, procedures, trial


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


def _endings(make_scene, procedure, level):
  scene = make_scene(procedure, level)
  return [trial.run_trial(scene, controllers.ZeroController(), s, procedure)
          for s in procedure.level_trials(level)]


@pytest.mark.parametrize("name", procedures.NAMES)
def test_the_standing_stand_in_is_refused_where_it_starts(name):
  procedure = procedures.get(name, levels=2, trials=2)
  for result in _endings(fake_world.make_standing_scene, procedure, 1):
    ending = result.ending
    assert (ending.outcome, ending.reason, ending.time) == ("refused", "stopped_before_edge", 2.0)
    assert ending.x == pytest.approx(-result.spec.start_distance)
    assert result.footfalls and all(f.initial for f in result.footfalls)


@pytest.mark.parametrize("name", procedures.NAMES)
def test_the_cautious_stand_in_crosses_the_easy_and_stops_before_the_hard(name):
  procedure = procedures.get(name, levels=2, trials=2)
  assert {r.ending.outcome for r in _endings(fake_world.make_cautious_scene, procedure, 0)} == {
      "success"}
  for result in _endings(fake_world.make_cautious_scene, procedure, 1):
    ending = result.ending
    assert (ending.outcome, ending.reason) == ("refused", "stopped_before_edge")
    assert ending.x == pytest.approx(-fake_world.STOP_BEFORE_EDGE)
    assert not result.footfalls[-1].initial  # it walked there


def test_an_unknown_behaviour_is_refused():
  with pytest.raises(ValueError, match="behaviour"):
    fake_world.FakeScene("gap", 0.5, behaviour="dance")
