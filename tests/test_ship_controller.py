"""tools/ship_controller.py: a shipped controller, its stages and its curve."""
import importlib.util
import json
import os
import pathlib

import pytest

import agents
from agents.controllers import checkpoint
from agents.controllers import composition
from agents.controllers import heading_hold
from agents.training import loggers
from agents.controllers import standing
from agents.controllers import turning
from agents import train

cassie_suite = pytest.importorskip('cassie_suite')


def cassie_suite_timestep():
  return cassie_suite.load('visual_single_gaps', terrain='gap', seed=0).reset()
ROOT = pathlib.Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location('ship_controller', ROOT / 'tools' / 'ship_controller.py')
ship_controller = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ship_controller)

RUN = ['--task', 'blind', '--num-workers', '0', '--eval-episodes', '0', '--no-progress']
TINY = RUN + ['--set', 'hidden_sizes=16', '--set', 'critic_hidden_sizes=16',
              '--set', 'num_envs=2', '--set', 'rollout_length=64',
              '--set', 'sequence_length=32', '--set', 'num_minibatches=2',
              '--set', 'num_epochs=1']


@pytest.mark.slow
def test_ships_a_two_stage_curriculum_with_its_lineage(tmp_path):
  first, second = str(tmp_path / 'first'), str(tmp_path / 'second')
  assert train.main(TINY + ['--samples', '256', '--workdir', first]) == 0
  assert train.main(TINY + ['--samples', '128', '--workdir', second, '--init-from', first,
                            '--set', 'discount=0.99', '--env', 'min_reward=0.4']) == 0
  # The first run goes on after the second started from it: those rows are not the lineage's.
  assert train.main(RUN + ['--samples', '384', '--workdir', first, '--resume']) == 0
  out = str(tmp_path / 'shipped')
  info = ship_controller.ship(second, out)
  assert info['total_samples'] == 256 + 128 and info['samples'] == 128
  assert [s['samples'] for s in info['stages']] == [256, 128]
  assert info['stages'][1]['config_changes'] == {'discount': 0.99}
  assert info['stages'][1]['task_overrides'] == {'min_reward': 0.4}
  rows = loggers.read_csv(os.path.join(out, 'lineage_metrics.csv'))
  assert [(r['stage'], int(r['total_samples'])) for r in rows] == [
      ('0', 128), ('0', 256), ('1', 384)]
  assert [r['iteration'] for r in loggers.read_csv(os.path.join(out, 'metrics.csv'))] == ['1']
  assert os.path.getsize(os.path.join(out, 'learning_curve.png')) > 1000
  with open(os.path.join(out, 'metadata.json')) as f:
    assert json.load(f)['sha256'] == checkpoint.file_sha256(os.path.join(out, 'checkpoint.npz'))
  agents.load_controller(out)  # the shipped checkpoint loads

  # A fresh checkout has no runs/: resumed from the shipment, the last stage
  # ships again with the earlier stages taken from the earlier shipment.
  with open(os.path.join(out, 'metadata.json')) as f:
    before = json.load(f)
  import shutil
  shutil.rmtree(first)
  assert train.main(RUN + ['--samples', '256', '--workdir', second, '--resume',
                           '--env', 'min_reward=0.4']) == 0
  info = ship_controller.ship(second, out)
  assert [s['samples'] for s in info['stages']] == [256, 256]
  assert info['stages'][0]['config'] == before['stages'][0]['config']
  assert info['stages'][1]['config_changes'] == {'discount': 0.99}
  rows = loggers.read_csv(os.path.join(out, 'lineage_metrics.csv'))
  assert [(r['stage'], int(r['total_samples'])) for r in rows] == [
      ('0', 128), ('0', 256), ('1', 384), ('1', 512)]

  # A stage started from the shipped controller itself, shipped over it:
  # the stages behind the replaced checkpoint come from its metadata.
  third = str(tmp_path / 'third')
  assert train.main(RUN + ['--samples', '128', '--workdir', third, '--init-from', out,
                           '--set', 'init_std=0.08']) == 0
  info = ship_controller.ship(third, out)
  assert [s['samples'] for s in info['stages']] == [256, 256, 128]
  assert info['total_samples'] == 640
  assert info['stages'][2]['config_changes'] == {'discount': 0.99, 'init_std': 0.08}
  rows = loggers.read_csv(os.path.join(out, 'lineage_metrics.csv'))
  assert [(r['stage'], int(r['total_samples'])) for r in rows] == [
      ('0', 128), ('0', 256), ('1', 384), ('1', 512), ('2', 640)]

  # Its evaluation names the checkpoint; shipping again (the run resumed)
  # keeps the stages and removes the evaluation of the replaced checkpoint.
  from agents import evaluate
  evaluate.main([out, '--episodes', '1', '--seconds', '0.1', '--bin-episodes', '1'])
  with open(os.path.join(out, 'evaluation.json')) as f:
    assert json.load(f)['controller_sha256'] == composition.checksum(out)
  assert composition.read_spec(out)['root']['kind'] == 'network'
  assert train.main(RUN + ['--samples', '256', '--workdir', third, '--resume']) == 0
  info = ship_controller.ship(third, out)
  assert [s['samples'] for s in info['stages']] == [256, 256, 256]
  assert not os.path.exists(os.path.join(out, 'evaluation.json'))


@pytest.mark.slow
def test_skills_and_the_hold_wrap_the_walker_and_a_new_walker_keeps_them(tmp_path):
  walker, stand, turn = (str(tmp_path / n) for n in ('walker', 'stand', 'turn'))
  for run in (walker, stand, turn):
    assert train.main(TINY + ['--samples', '128', '--workdir', run]) == 0
  out = str(tmp_path / 'controllers' / 'blind')
  ship_controller.ship(walker, out)
  ship_controller.attach_standing(stand, out)
  ship_controller.attach_turning(turn, out)
  spec = ship_controller.attach_heading_hold(out)
  assert composition.describe_spec(spec['root']) == (
      'heading_hold(turn_walk(stand_walk(network(checkpoint.npz), '
      'network(standing/checkpoint.npz)), network(turning/checkpoint.npz)))')
  controller = agents.load_controller(out)
  assert isinstance(controller, heading_hold.HeadingHoldController)
  assert isinstance(controller.inner, turning.TurnWalkController)
  assert isinstance(controller.inner.straight, standing.StandWalkController)
  # A walker that sees the pelvis velocity: shipped into the same place, the
  # standing network is widened to its observation, the rest kept.
  seeing = str(tmp_path / 'seeing')
  assert train.main(TINY + ['--samples', '128', '--workdir', seeing,
                            '--env', 'observe_velocity=true']) == 0
  ship_controller.ship(seeing, out)
  after = composition.read_spec(out)
  assert composition.describe_spec(after['root']) == composition.describe_spec(spec['root'])
  stand_meta = checkpoint.read_metadata(os.path.join(out, 'standing', 'checkpoint.npz'))
  assert ['walker/heading_frame_velocity', 3] in stand_meta['observation_layout']
  agents.load_controller(out)  # checksums rewritten: it loads


def _shipped_tiny_base(tmp_path):
  """A one-iteration blind run shipped as controllers/base; (base, out dir)."""
  base_run, out = str(tmp_path / 'base'), str(tmp_path / 'controllers' / 'visual')
  assert train.main(TINY + ['--samples', '64', '--workdir', base_run]) == 0
  base = str(tmp_path / 'controllers' / 'base')
  ship_controller.ship(base_run, base)
  return base, out


@pytest.mark.slow
def test_a_residual_run_ships_as_a_residual_on_its_base(tmp_path):
  base, out = _shipped_tiny_base(tmp_path)
  run = str(tmp_path / 'visual')
  assert train.main(['--task', 'visual_single_gaps', '--blind', base, '--num-workers', '0',
                     '--eval-episodes', '0', '--no-progress', '--samples', '384',
                     '--snapshot-every', '128', '--workdir', run] + TINY[len(RUN):]) == 0
  assert sorted(os.listdir(os.path.join(run, 'snapshots'))) == ['128.npz', '256.npz', '384.npz']
  info = ship_controller.ship(run, out, snapshots_kept=3)
  root = composition.read_spec(out)['root']
  assert root['kind'] == 'residual' and root['base']['controller'] == os.path.join('..', 'base')
  assert root['base']['sha256'] == composition.checksum(base)
  assert agents.load_controller(out).describe()['base']['kind'] == 'network'
  # What it cost against the study's budget (single-test: 20k x 50k samples).
  assert info['study_samples'] == 10 ** 9 and info['fraction_of_study'] == 384 / 10 ** 9
  assert os.path.getsize(os.path.join(out, 'success_curve.png')) > 1000
  # Snapshots travel without the optimiser and critic, and load as controllers.
  assert info['snapshots'] == [128, 256, 384]
  snapshot = os.path.join(out, 'snapshots', '256.npz')
  assert os.path.getsize(snapshot) < os.path.getsize(os.path.join(run, 'snapshots', '256.npz')) / 2
  agents.load_controller(snapshot).act(cassie_suite_timestep())
  # Reshipping leaves a snapshot shipped before as it was (no new bytes to commit).
  written = os.stat(snapshot).st_mtime_ns
  ship_controller.ship(run, out, snapshots_kept=3)
  assert os.stat(snapshot).st_mtime_ns == written
  # Shipped as its policy alone, the checkpoint is the final snapshot's bytes: one blob.
  policy = str(tmp_path / 'controllers' / 'policy')
  ship_controller.ship(run, policy, policy_only=True)
  assert (pathlib.Path(policy, 'checkpoint.npz').read_bytes()
          == pathlib.Path(policy, 'snapshots', '384.npz').read_bytes())
  # By default the final snapshot alone ships: it costs no second blob.
  assert sorted(os.listdir(os.path.join(policy, 'snapshots'))) == ['384.npz']
  two = ship_controller.ship(run, str(tmp_path / 'controllers' / 'two'), snapshots_kept=2)
  assert two['snapshots'] == [128, 384]
  # A run whose last snapshot came before its checkpoint ships none by
  # default (that earlier policy would be a second blob no result names);
  # asked for, one is the last.
  os.remove(os.path.join(run, 'snapshots', '384.npz'))
  early = str(tmp_path / 'controllers' / 'early')
  assert ship_controller.ship(run, early, policy_only=True)['snapshots'] == []
  assert not os.path.exists(os.path.join(early, 'snapshots'))
  assert ship_controller.ship(run, early, snapshots_kept=1)['snapshots'] == [256]
  assert agents.load_controller(policy).describe()['base']['kind'] == 'network'
  # The shipped directory is its run as of the checkpoint: a later session
  # copies it back and resumes.
  import shutil  # pylint: disable=import-outside-toplevel
  again = str(tmp_path / 'again')
  shutil.copytree(out, again)
  assert train.main(['--task', 'visual_single_gaps', '--num-workers', '0', '--eval-episodes',
                     '0', '--no-progress', '--samples', '512', '--workdir', again,
                     '--resume']) == 0
  assert checkpoint.read_metadata(os.path.join(again, 'checkpoint.npz'))['iterations'] == 4


@pytest.mark.slow
def test_a_residual_with_a_command_offset_ships_with_it(tmp_path):
  base, out = _shipped_tiny_base(tmp_path)
  run = str(tmp_path / 'visual')
  assert train.main(['--task', 'visual_single_gaps', '--blind', base, '--num-workers', '0',
                     '--eval-episodes', '0', '--no-progress', '--samples', '256',
                     '--snapshot-every', '128', '--workdir', run, '--command-offset', '0.5',
                     '--command-offset-gain', '5'] + TINY[len(RUN):]) == 0
  info = ship_controller.ship(run, out, snapshots_kept=2)
  offset = {'observation': 'command', 'index': 0, 'limit': 0.5, 'gain': 5.0}
  assert info['command_offset'] == offset
  assert 'offsetting the base\'s command[0] by up to 0.5 (gain 5)' in composition.read_spec(
      out)['description']
  for path in (out, os.path.join(out, 'snapshots', '128.npz')):
    controller = agents.load_controller(path)
    assert controller.describe()['command_offset'] == offset
    assert controller.act(cassie_suite_timestep()).shape == (12,)


@pytest.mark.slow
def test_a_policy_only_shipment_acts_as_the_whole_one_and_refuses_a_resume(tmp_path, capsys):
  run = str(tmp_path / 'run')
  assert train.main(TINY + ['--samples', '128', '--workdir', run]) == 0
  whole, policy = str(tmp_path / 'whole'), str(tmp_path / 'policy')
  ship_controller.ship(run, whole)
  info = ship_controller.ship(run, policy, policy_only=True)
  flat, metadata = checkpoint.load(os.path.join(policy, 'checkpoint.npz'))
  assert flat and all(k.startswith(('params/actor/', 'normalizer/')) for k in flat)
  assert metadata['training_state'] == ship_controller.POLICY_ONLY_NOTE
  assert info['sha256'] == checkpoint.file_sha256(os.path.join(policy, 'checkpoint.npz'))
  assert (os.path.getsize(os.path.join(policy, 'checkpoint.npz'))
          < os.path.getsize(os.path.join(whole, 'checkpoint.npz')) / 2)
  env = cassie_suite.load('blind', seed=3)
  acting = [agents.load_controller(d) for d in (whole, policy)]
  timestep = env.reset()
  for _ in range(20):
    actions = [c.act(timestep) for c in acting]
    assert (actions[0] == actions[1]).all()
    timestep = env.step(actions[0])
  assert train.main(RUN + ['--samples', '256', '--workdir', policy, '--resume']) == 2
  assert 'holds a policy alone' in capsys.readouterr().err


def test_a_config_field_newer_than_the_first_stage_is_no_change_at_its_default():
  first = {k: v for k, v in ship_controller.config_lib.PPOConfig().to_dict().items()
           if k != 'noise_correlation'}  # a stage run before the field existed
  later = dict(ship_controller.config_lib.PPOConfig().to_dict(), discount=0.99)
  summary = ship_controller._stage_summary(  # pylint: disable=protected-access
      1, {'run': 'r', 'samples': 1, 'metadata': {'config': later}}, first)
  assert summary['config_changes'] == {'discount': 0.99}
  later['noise_correlation'] = 0.9
  summary = ship_controller._stage_summary(  # pylint: disable=protected-access
      1, {'run': 'r', 'samples': 1, 'metadata': {'config': later}}, first)
  assert summary['config_changes'] == {'discount': 0.99, 'noise_correlation': 0.9}


def test_a_bad_snapshot_count_is_refused_by_name(tmp_path):
  import subprocess  # pylint: disable=import-outside-toplevel
  import sys  # pylint: disable=import-outside-toplevel
  for value in (['--snapshots', 'x'], ['--snapshots']):
    done = subprocess.run([sys.executable, str(ROOT / 'tools' / 'ship_controller.py'),
                           str(tmp_path / 'run'), str(tmp_path / 'out')] + value,
                          capture_output=True, text=True, cwd=ROOT, check=False)
    assert done.returncode == 2 and '--snapshots takes a count' in done.stderr
    assert 'Traceback' not in done.stderr
  assert not os.listdir(tmp_path)
