"""tools/ship_controller.py: a shipped controller, its stages and its curve."""
import importlib.util
import json
import os
import pathlib

import pytest

import agents
from agents import checkpoint
from agents import loggers
from agents import train

pytest.importorskip('cassie_suite')
ROOT = pathlib.Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location('ship_controller', ROOT / 'tools' / 'ship_controller.py')
ship_controller = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ship_controller)

RUN = ['--task', 'blind', '--num-workers', '0', '--eval-episodes', '0', '--no-progress']
TINY = RUN + ['--set', 'hidden_sizes=16', '--set', 'critic_hidden_sizes=16',
              '--set', 'num_envs=2', '--set', 'rollout_length=64',
              '--set', 'sequence_length=32', '--set', 'num_minibatches=2',
              '--set', 'num_epochs=1']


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
    assert json.load(f)['checkpoint_sha256'] == checkpoint.file_sha256(
        os.path.join(out, 'checkpoint.npz'))
  assert train.main(RUN + ['--samples', '256', '--workdir', third, '--resume']) == 0
  info = ship_controller.ship(third, out)
  assert [s['samples'] for s in info['stages']] == [256, 256, 256]
  assert not os.path.exists(os.path.join(out, 'evaluation.json'))
