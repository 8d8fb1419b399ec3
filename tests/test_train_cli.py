"""`python -m agents.train`: argument errors, and a real run on `blind`."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import agents
from agents.controllers import checkpoint
from agents.controllers import composition
from agents.training import loggers
from agents import train
from agents.training import trainer

cassie_suite = pytest.importorskip('cassie_suite')

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

TINY = ['--set', 'hidden_sizes=16', '--set', 'critic_hidden_sizes=16',
        '--set', 'num_envs=2', '--set', 'rollout_length=64',
        '--set', 'sequence_length=32', '--set', 'num_minibatches=2',
        '--set', 'num_epochs=2']


def fails_with(capsys, argv, message):
  with pytest.raises(SystemExit) as exit_info:
    train.main(argv)
  assert exit_info.value.code == 2
  assert message in capsys.readouterr().err


def test_bad_arguments_give_clear_messages(capsys, tmp_path):
  workdir = str(tmp_path / 'run')
  base = ['--samples', '100', '--workdir', workdir]
  fails_with(capsys, ['--task', 'nonsense'] + base, "unknown task 'nonsense'")
  fails_with(capsys, ['--task', 'blind', '--samples', 'lots', '--workdir',
                      workdir], '--samples must be a number')
  fails_with(capsys, ['--task', 'blind', '--samples', '-5', '--workdir',
                      workdir], '--samples must be >= 1')
  fails_with(capsys, ['--task', 'blind'] + base + ['--set', 'learning_rat=1'],
             "unknown config field 'learning_rat'")
  fails_with(capsys, ['--task', 'blind'] + base + ['--set', 'num_envs=many'],
             '--set num_envs')
  fails_with(capsys,
             ['--task', 'blind'] + base + ['--set', 'sequence_length=60'],
             'must divide')
  fails_with(capsys, ['--task', 'blind'] + base + ['--resume'],
             'no checkpoint file')
  fails_with(capsys, ['--task', 'blind'] + base + ['--resume', '--env', 'assistance=1.0'],
             'start a new stage')
  fails_with(capsys, ['--task', 'blind', '--workdir', workdir], '--samples')
  # Broken JSON is said to be broken JSON, naming the key; nothing is written.
  fails_with(capsys, ['--task', 'blind'] + base + ['--env', 'command_ranges={"modes": {"walk": 1}'],
             '--env command_ranges: the value did not parse as JSON')
  fails_with(capsys, ['--task', 'blind'] + base + ['--env', 'command=[0.8, 0'],
             '--env command: the value did not parse as JSON')
  assert not os.path.exists(workdir)


def test_overrides_are_typed():
  config = train.config_from_overrides(
      ['hidden_sizes=32,32', 'learn_std=true', 'target_kl=none',
       'discount=0.9'])
  assert config.hidden_sizes == (32, 32) and config.learn_std
  assert config.target_kl is None and config.discount == 0.9


@pytest.mark.slow
def test_trains_blind_end_to_end_and_resumes(tmp_path):
  workdir = str(tmp_path / 'blind')
  command = [sys.executable, '-m', 'agents.train', '--task', 'blind',
             '--samples', '256', '--workdir', workdir, '--num-workers', '2',
             '--eval-episodes', '1'] + TINY
  env = dict(os.environ, MUJOCO_GL='disable')
  repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
  env['PYTHONPATH'] = repo + os.pathsep + env.get('PYTHONPATH', '')
  done = subprocess.run(command, capture_output=True, text=True, env=env,
                        cwd=repo, timeout=300, check=False)
  assert done.returncode == 0, done.stderr[-3000:]
  assert 'samples/s' in done.stderr
  assert 'deterministic evaluation' in done.stdout
  for name in ('checkpoint.npz', 'metrics.csv', 'learning_curve.png',
               'eval.json'):
    assert os.path.exists(os.path.join(workdir, name)), name
  rows = loggers.read_csv(os.path.join(workdir, 'metrics.csv'))
  assert [r['iteration'] for r in rows] == ['1', '2']
  metadata = checkpoint.read_metadata(os.path.join(workdir, 'checkpoint.npz'))
  assert metadata['task'] == 'blind' and metadata['samples'] == 256
  assert metadata['iterations'] == 2 and metadata['seed'] == 0
  assert metadata['mirror_loss']  # The world's mirror maps were found.
  episodes_path = os.path.join(workdir, 'episodes.jsonl')
  with open(episodes_path) as f:
    lines = [json.loads(line) for line in f]
  assert [line['iteration'] for line in lines] == [1, 2]
  assert all(len(line['reward_terms']) == 14 for line in lines)
  assert all(0 < sum(line['reward_terms'].values()) <= 1 for line in lines)
  # A line written after the last checkpoint (a crash) is dropped on resume.
  # So is a line torn by a crash mid-write.
  with open(episodes_path, 'a') as f:
    f.write(json.dumps({'iteration': 3, 'samples': 384, 'end_reasons': {},
                        'reward_terms': {}}) + '\n')
    f.write('{"iteration": 4, "samp')

  controller = agents.load_controller(workdir)
  world = cassie_suite.load('blind', seed=1)
  timestep = world.reset()
  for _ in range(5):
    timestep = world.step(controller.act(timestep))

  # Asking for more samples with --resume continues the same run.
  resumed = subprocess.run(
      [sys.executable, '-m', 'agents.train', '--task', 'blind', '--samples',
       '384', '--workdir', workdir, '--resume', '--num-workers', '0',
       '--eval-episodes', '0', '--no-progress'],
      capture_output=True, text=True, env=env, cwd=repo, timeout=300,
      check=False)
  assert resumed.returncode == 0, resumed.stderr[-3000:]
  metadata = checkpoint.read_metadata(os.path.join(workdir, 'checkpoint.npz'))
  assert metadata['iterations'] == 3
  with open(episodes_path) as f:
    lines = [json.loads(line) for line in f]
  assert [line['iteration'] for line in lines] == [1, 2, 3]
  assert lines[-1]['reward_terms']  # the resumed run's own line, not the stale one


def test_task_overrides_are_read_as_json():
  from agents import train as train_cli
  assert train_cli.task_overrides_from(["min_reward=0.4", "command=[0.8,0,0]", "terrain=gap"]) == {
      "min_reward": 0.4, "command": (0.8, 0, 0), "terrain": "gap"}
  import pytest as _pytest
  with _pytest.raises(ValueError, match="key=value"):
    train_cli.task_overrides_from(["min_reward"])


def _adam_count(path):
  state, _ = checkpoint.load(path)
  counts = [v for k, v in state.items() if k.startswith('opt_state/') and k.endswith('/count')]
  assert counts
  return int(counts[0])


@pytest.mark.slow
def test_init_from_carries_adams_moments_unless_told_not_to(tmp_path):
  base = ['--task', 'blind', '--num-workers', '0', '--eval-episodes', '0',
          '--no-progress', '--samples', '128'] + TINY
  first = str(tmp_path / 'first')
  assert train.main(base + ['--workdir', first]) == 0
  # Learning rate 0: the policy stays put, so every stage applies all of its
  # minibatch updates and the counts add up exactly.
  frozen = ['--set', 'learning_rate=0', '--set', 'critic_learning_rate=0']
  carried, fresh = str(tmp_path / 'carried'), str(tmp_path / 'fresh')
  assert train.main(base + frozen + ['--workdir', carried, '--init-from', first]) == 0
  assert train.main(base + frozen + ['--workdir', fresh, '--init-from', first,
                                     '--fresh-optimizer']) == 0
  source = _adam_count(os.path.join(first, 'checkpoint.npz'))
  own = _adam_count(os.path.join(fresh, 'checkpoint.npz'))
  assert source > 0 and own > 0
  assert _adam_count(os.path.join(carried, 'checkpoint.npz')) == source + own
  assert checkpoint.read_metadata(os.path.join(carried, 'checkpoint.npz'))[
      'init_from']['optimizer'] == 'carried'
  assert checkpoint.read_metadata(os.path.join(fresh, 'checkpoint.npz'))[
      'init_from']['optimizer'] == 'fresh'
  import pytest as _pytest
  with _pytest.raises(SystemExit):
    train.main(base + ['--workdir', str(tmp_path / 'x'), '--fresh-optimizer'])


@pytest.mark.slow
def test_init_from_starts_a_curriculum_stage(tmp_path, capsys):
  first = str(tmp_path / 'first')
  base = ['--task', 'blind', '--num-workers', '0', '--eval-episodes', '0',
          '--no-progress'] + TINY
  assert train.main(base + ['--samples', '128', '--workdir', first]) == 0
  # 64-step rollouts never reach the 300-step episode limit: it says so.
  assert ('rollout_length 64 is shorter than the episode limit (300 steps)'
          in capsys.readouterr().out)
  source = os.path.join(first, 'checkpoint.npz')
  source_state, _ = checkpoint.load(source)
  second = str(tmp_path / 'second')
  stage = ['--samples', '128', '--workdir', second, '--init-from', first,
           '--env', 'command_ranges={"forward": [0.5, 1.0], "modes": {"walk": 1}}']
  # Learning turned off: the stage must start exactly where the source ended.
  assert train.main(base + stage + ['--set', 'learning_rate=0',
                                    '--set', 'critic_learning_rate=0']) == 0
  state, metadata = checkpoint.load(os.path.join(second, 'checkpoint.npz'))
  params = [k for k in state if k.startswith('params/')]
  assert params
  for key in params:
    np.testing.assert_array_equal(state[key], source_state[key])
  assert metadata['iterations'] == 1 and metadata['samples'] == 128
  assert metadata['init_from']['sha256'] == checkpoint.file_sha256(source)
  assert metadata['init_from']['samples'] == 128
  assert metadata['total_samples'] == 256
  assert metadata['task_overrides']['command_ranges']['modes'] == {'walk': 1}
  # A third stage counts both earlier ones.
  third = str(tmp_path / 'third')
  assert train.main(base + ['--samples', '128', '--workdir', third,
                            '--init-from', second]) == 0
  third_metadata = checkpoint.read_metadata(os.path.join(third, 'checkpoint.npz'))
  assert third_metadata['total_samples'] == 384
  # Its config is the second stage's (learning turned off, tiny network),
  # not the defaults; --set changes a field on top.
  assert third_metadata['config']['learning_rate'] == 0
  assert third_metadata['config']['hidden_sizes'] == [16]
  fourth = str(tmp_path / 'fourth')
  capsys.readouterr()
  assert train.main(base + ['--samples', '128', '--workdir', fourth,
                            '--init-from', third, '--set', 'learning_rate=1e-4',
                            '--env', 'time_limit=1.0']) == 0
  assert 'shorter than the episode limit' not in capsys.readouterr().out  # 50-step episodes
  fourth_config = checkpoint.read_metadata(os.path.join(fourth, 'checkpoint.npz'))['config']
  assert fourth_config['learning_rate'] == 1e-4 and fourth_config['critic_learning_rate'] == 0
  # Resumed without --env, a run keeps the task options it recorded; an
  # --env that contradicts them is refused.
  plain = base[:base.index('--set')]  # a resumed run takes its config as recorded
  assert train.main(plain + ['--samples', '256', '--workdir', fourth, '--resume']) == 0
  resumed = checkpoint.read_metadata(os.path.join(fourth, 'checkpoint.npz'))
  assert resumed['iterations'] == 2 and resumed['task_overrides'] == {'time_limit': 1.0}
  assert train.main(plain + ['--samples', '384', '--workdir', fourth, '--resume',
                             '--env', 'time_limit=2.0']) == 2
  assert "'task_overrides'" in capsys.readouterr().err
  fails_with(capsys, base + ['--samples', '128', '--workdir', str(tmp_path / 'none'),
                             '--init-from', str(tmp_path / 'missing')], 'missing')
  # It cannot be combined with --resume, and a network that does not fit is refused.
  fails_with(capsys, base + ['--samples', '256', '--workdir', second, '--resume',
                             '--init-from', first], 'cannot be combined')
  wide = str(tmp_path / 'wide')
  assert train.main(base + ['--samples', '128', '--workdir', wide,
                            '--init-from', first,
                            '--set', 'hidden_sizes=32']) == 2
  assert 'does not fit' in capsys.readouterr().err


# A visual task on flat ground, 10-step episodes: the base is what is tested.
SHORT_VISUAL = ['--env', 'terrain=flat', '--env', 'time_limit=0.2', '--num-workers', '0',
                '--eval-episodes', '0', '--no-progress', '--samples', '128'] + TINY


@pytest.mark.slow
def test_a_visual_task_trains_a_residual_on_the_studys_base_by_default(
    tmp_path, capsys, monkeypatch):
  monkeypatch.chdir(REPO)
  monkeypatch.delenv(train.CONTROLLERS_VARIABLE, raising=False)
  help_text = ' '.join(train.make_parser().format_help().split())
  assert 'controllers/framework_blind' in help_text and "'none'" in help_text
  # As the README types it, no --blind: a residual on controllers/framework_blind.
  residual_run = str(tmp_path / 'residual')
  assert train.main(['--task', 'visual_combined', '--workdir', residual_run] + SHORT_VISUAL) == 0
  assert ('visual_combined: a residual on controllers/framework_blind, the study\'s base'
          in capsys.readouterr().out)
  metadata = checkpoint.read_metadata(os.path.join(residual_run, agents.CHECKPOINT_NAME))
  assert metadata['blind'] == {'path': os.path.join('controllers', 'framework_blind'),
                               'sha256': composition.checksum('controllers/framework_blind')}
  assert agents.load_controller(residual_run).describe()['kind'] == 'residual'
  # A resumed residual keeps its base: --blind none cannot take it away.
  fails_with(capsys, ['--task', 'visual_combined', '--workdir', residual_run, '--resume',
                      '--blind', 'none', '--samples', '256'], 'a resumed run keeps its base')

  # What the command line hands training, without training.
  runs = []
  monkeypatch.setattr(trainer, 'train', lambda *args, **kwargs: runs.append(kwargs))
  def base_of(argv):
    assert train.main(['--task', 'visual_combined', '--workdir', str(tmp_path / 'y')]
                      + argv + SHORT_VISUAL) == 0
    return runs.pop()['blind']
  # --blind none: a visual policy from scratch, no base.
  assert base_of(['--blind', 'none']) is None
  assert base_of(['--blind', 'controllers/framework_blind']) == 'controllers/framework_blind'
  # A stage sits on its source's base, or on none.
  assert base_of(['--init-from', residual_run]) == os.path.join('controllers', 'framework_blind')
  assert train.default_base('visual_combined', {'config': {}}, 'scratch.npz') is None
  assert train.default_base('blind') is None
  # Where the study's base is not to be found, the message says what to do.
  monkeypatch.setenv(train.CONTROLLERS_VARIABLE, str(tmp_path / 'nothing'))
  assert train.main(['--task', 'visual_combined', '--workdir', str(tmp_path / 'x')]
                    + SHORT_VISUAL) == 2
  error = capsys.readouterr().err
  assert 'framework_blind' in error and '--blind none' in error
  assert not os.path.exists(str(tmp_path / 'x')) and not runs
