"""Checkpoints: round trip, atomic writes, clear errors, exact resume."""

import json
import os
import zipfile

import numpy as np
import pytest

from agents.controllers import checkpoint
from agents.training import loggers
from agents.training import trainer
import toy_envs


def sample_tree():
  return {'params': {'w': np.arange(6, dtype=np.float32).reshape(2, 3),
                     'b': np.zeros(3, np.float32)},
          'step': (np.asarray(7, np.int32), np.asarray(0.5, np.float64))}


def test_round_trip_keeps_values_dtypes_and_metadata(tmp_path):
  path = str(tmp_path / 'c.npz')
  checkpoint.save(path, sample_tree(), {'task': 'toy', 'samples': 10})
  tree, metadata = checkpoint.load(path, template=sample_tree())
  np.testing.assert_array_equal(tree['params']['w'],
                                sample_tree()['params']['w'])
  assert tree['step'][0].dtype == np.int32 and tree['step'][1] == 0.5
  assert metadata['task'] == 'toy' and metadata['samples'] == 10
  for key in ('format_version', 'code_version', 'date'):
    assert key in metadata
  with np.load(path, allow_pickle=False) as data:  # Plain arrays, no pickle.
    assert all(data[name].dtype != object for name in data.files)


def test_a_shape_only_template_rebuilds_the_tree_and_checks_each_leaf(tmp_path):
  """Loading a policy builds its template with jax.eval_shape (no compiled
  initialisers): shapes and dtypes alone must restore and check the tree."""
  import jax  # pylint: disable=import-outside-toplevel
  path = str(tmp_path / 'c.npz')
  checkpoint.save(path, sample_tree(), {})
  shapes = jax.tree.map(lambda a: jax.ShapeDtypeStruct(a.shape, a.dtype), sample_tree())
  tree, _ = checkpoint.load(path, template=shapes)
  np.testing.assert_array_equal(tree['params']['w'], sample_tree()['params']['w'])
  wrong = dict(shapes, params=dict(shapes['params'],
                                   b=jax.ShapeDtypeStruct((4,), np.float32)))
  with pytest.raises(checkpoint.CheckpointError, match=r"shape \(3,\)"):
    checkpoint.load(path, template=wrong)


def test_failed_write_leaves_the_previous_checkpoint(tmp_path, monkeypatch):
  path = str(tmp_path / 'c.npz')
  checkpoint.save(path, sample_tree(), {'samples': 1})

  def crash(*args, **kwargs):
    raise OSError('disk full')

  monkeypatch.setattr(np, 'savez', crash)
  with pytest.raises(OSError, match='disk full'):
    checkpoint.save(path, sample_tree(), {'samples': 2})
  assert checkpoint.read_metadata(path)['samples'] == 1
  assert os.listdir(tmp_path) == ['c.npz']  # No temporary file left behind.


def test_truncated_file_names_the_file(tmp_path):
  path = str(tmp_path / 'c.npz')
  checkpoint.save(path, sample_tree(), {})
  with open(path, 'rb') as f:
    content = f.read()
  with open(path, 'wb') as f:
    f.write(content[:len(content) // 2])
  with pytest.raises(checkpoint.CheckpointError,
                     match=r'c\.npz.*truncated or corrupt'):
    checkpoint.load(path)


def test_corrupted_bytes_are_detected(tmp_path):
  path = str(tmp_path / 'c.npz')
  checkpoint.save(path, {'w': np.zeros(1000, np.float32)}, {})
  with zipfile.ZipFile(path) as archive:
    info = archive.getinfo('tree/w.npy')
  content = bytearray(open(path, 'rb').read())
  content[info.header_offset + 200] ^= 0xFF  # Inside the array data.
  open(path, 'wb').write(bytes(content))
  with pytest.raises(checkpoint.CheckpointError, match=r'c\.npz'):
    checkpoint.load(path)


def test_mismatched_checkpoint_names_the_array(tmp_path):
  path = str(tmp_path / 'c.npz')
  checkpoint.save(path, sample_tree(), {'task': 'toy'})
  other = sample_tree()
  other['params']['w'] = np.zeros((3, 3), np.float32)
  with pytest.raises(checkpoint.CheckpointError,
                     match=r'params/w.*\(2, 3\).*\(3, 3\)'):
    checkpoint.load(path, template=other)
  del other['params']['b']
  with pytest.raises(checkpoint.CheckpointError, match='unexpected'):
    checkpoint.load(path, template=other)
  with pytest.raises(checkpoint.CheckpointError,
                     match="'task' is 'toy', expected 'blind'"):
    checkpoint.load(path, expect={'task': 'blind'})


def test_missing_and_foreign_files(tmp_path):
  with pytest.raises(checkpoint.CheckpointError, match='no checkpoint file'):
    checkpoint.load(str(tmp_path / 'nothing.npz'))
  foreign = str(tmp_path / 'foreign.npz')
  np.savez(foreign, a=np.zeros(2))
  with pytest.raises(checkpoint.CheckpointError, match='no metadata'):
    checkpoint.load(foreign)
  pickled = str(tmp_path / 'pickled.npz')
  np.savez(pickled, __metadata__=np.array([{'a': 1}], dtype=object))
  with pytest.raises(checkpoint.CheckpointError, match='pickled.npz'):
    checkpoint.load(pickled)


def run(workdir, samples, resume, env=toy_envs.PointMass):
  config = toy_envs.tiny_config(num_envs=2, rollout_length=32,
                                sequence_length=16)
  return trainer.train(env, 'point_mass', config, str(workdir),
                     samples, seed=3, resume=resume, num_workers=0,
                     checkpoint_interval_seconds=0.0, eval_episodes=0,
                     show_progress=False, log=lambda _: None)


@pytest.mark.slow
def test_resumed_run_matches_uninterrupted_run(tmp_path):
  run(tmp_path / 'straight', 3 * 64, resume=False)
  run(tmp_path / 'resumed', 1 * 64, resume=False)
  run(tmp_path / 'resumed', 3 * 64, resume=True)
  straight, meta_a = checkpoint.load(
      str(tmp_path / 'straight' / 'checkpoint.npz'))
  resumed, meta_b = checkpoint.load(
      str(tmp_path / 'resumed' / 'checkpoint.npz'))
  assert meta_a['iterations'] == meta_b['iterations'] == 3
  assert sorted(straight) == sorted(resumed)
  for key in straight:
    np.testing.assert_array_equal(straight[key], resumed[key], err_msg=key)
  rows_a = loggers.read_csv(str(tmp_path / 'straight' / 'metrics.csv'))
  rows_b = loggers.read_csv(str(tmp_path / 'resumed' / 'metrics.csv'))
  assert [r['iteration'] for r in rows_b] == ['1', '2', '3']
  for a, b in zip(rows_a, rows_b):
    for key in ('episode_return', 'policy_loss', 'value_loss', 'approx_kl'):
      assert a[key] == b[key], key


@pytest.mark.slow
def test_a_resumed_run_carries_its_environments_curricula_on(tmp_path):
  """Environments with a curriculum (toy_envs.CurriculumPointMass): the
  checkpoint records each one's state, and a resumed run puts it back, so
  it ends where the uninterrupted run ends, parameters and levels alike."""
  env = toy_envs.CurriculumPointMass
  run(tmp_path / 'straight', 3 * 64, resume=False, env=env)
  run(tmp_path / 'resumed', 1 * 64, resume=False, env=env)
  _, first = checkpoint.load(str(tmp_path / 'resumed' / 'checkpoint.npz'))
  assert len(first['curricula']) == 2 and first['curricula'][0]['pending'] is not None
  run(tmp_path / 'resumed', 3 * 64, resume=True, env=env)
  straight, meta_a = checkpoint.load(str(tmp_path / 'straight' / 'checkpoint.npz'))
  resumed, meta_b = checkpoint.load(str(tmp_path / 'resumed' / 'checkpoint.npz'))
  assert meta_a['curricula'] == meta_b['curricula']
  assert any(state['level'] > 0 for state in meta_a['curricula'])
  for key in straight:
    np.testing.assert_array_equal(straight[key], resumed[key], err_msg=key)


@pytest.mark.slow
def test_resume_refuses_a_different_config(tmp_path):
  run(tmp_path, 64, resume=False)
  config = toy_envs.tiny_config(num_envs=2, rollout_length=32,
                                sequence_length=16, learning_rate=0.5)
  with pytest.raises(checkpoint.CheckpointError, match="'config'"):
    trainer.train(toy_envs.PointMass, 'point_mass', config, str(tmp_path), 128,
                seed=3, resume=True, num_workers=0, eval_episodes=0,
                show_progress=False, log=lambda _: None)
  with pytest.raises(FileExistsError, match='--resume'):
    run(tmp_path, 64, resume=False)


@pytest.mark.slow
def test_a_rerun_after_a_crash_before_the_first_checkpoint_repeats_no_rows(tmp_path):
  # The crashed run: three iterations logged, no checkpoint, a save torn mid-write.
  with open(tmp_path / 'metrics.csv', 'w') as f:
    f.write(','.join(trainer.METRIC_FIELDS) + '\n')
    f.writelines(f'{i},{64 * i}' + ',' * (len(trainer.METRIC_FIELDS) - 2) + '\n'
                 for i in (1, 2, 3))
  with open(tmp_path / 'episodes.jsonl', 'w') as f:
    f.writelines(json.dumps({'iteration': i, 'samples': 64 * i}) + '\n' for i in (1, 2, 3))
  (tmp_path / '.checkpoint.npz.abc123.tmp').write_bytes(b'torn')
  (tmp_path / 'snapshots').mkdir()
  (tmp_path / 'snapshots' / '.64.npz.def456.tmp').write_bytes(b'torn')
  run(tmp_path, 2 * 64, resume=False)
  rows = loggers.read_csv(str(tmp_path / 'metrics.csv'))
  assert [r['iteration'] for r in rows] == ['1', '2']
  assert rows[0]['episode_return']  # the new run's rows, in its own columns
  if os.path.exists(tmp_path / 'episodes.jsonl'):
    with open(tmp_path / 'episodes.jsonl') as f:
      assert [json.loads(line)['iteration'] for line in f] in ([], [1, 2])
  leftovers = [p for p in tmp_path.rglob('*.tmp')]
  assert not leftovers, leftovers


def test_truncating_metrics_is_atomic(tmp_path, monkeypatch):
  path = str(tmp_path / 'metrics.csv')
  with open(path, 'w') as f:
    f.write('iteration,samples\n1,64\n2,128\n3,192\n')

  def crash(*unused):
    raise KeyboardInterrupt  # a kill between writing the new file and publishing it

  monkeypatch.setattr(trainer.os, 'replace', crash)
  with pytest.raises(KeyboardInterrupt):
    trainer._truncate_metrics(path, 2)  # pylint: disable=protected-access
  with open(path) as f:
    assert f.read() == 'iteration,samples\n1,64\n2,128\n3,192\n'  # untouched
  monkeypatch.undo()
  trainer._truncate_metrics(path, 2)  # pylint: disable=protected-access
  assert [r['iteration'] for r in loggers.read_csv(path)] == ['1', '2']
  assert os.listdir(tmp_path) == ['metrics.csv']
