"""Terminal and CSV loggers, counter, progress bar and learning-curve plot."""

import io
import os

import pytest

from agents.training import counting
from agents.training import loggers
from agents.training import plotting
from agents.training import progress


def test_csv_logger_appends_under_one_header(tmp_path):
  path = str(tmp_path / 'm.csv')
  log = loggers.CSVLogger(path)
  log.write({'a': 1, 'b': 2.5})
  log.close()
  log = loggers.CSVLogger(path)  # A resumed run appends.
  log.write({'a': 3, 'b': 4.0})
  with pytest.raises(ValueError, match='not in header'):
    log.write({'a': 1, 'c': 2})
  log.close()
  assert loggers.read_csv(path) == [{'a': '1', 'b': '2.5'},
                                    {'a': '3', 'b': '4.0'}]


def test_terminal_logger_and_dispatcher():
  stream = io.StringIO()
  log = loggers.Dispatcher(
      [loggers.TerminalLogger('train', stream), loggers.NoOpLogger()])
  log.write({'steps': 10, 'rate': 123456.0})
  assert stream.getvalue() == '[train] steps = 10 | rate = 1.235e+05\n'


def test_counter():
  counter = counting.Counter()
  counter.increment(steps=3)
  assert counter.increment(steps=2, episodes=1) == {'steps': 5, 'episodes': 1}


def test_progress_bar_writes_plain_lines_when_not_a_terminal():
  stream = io.StringIO()
  bar = progress.ProgressBar(100, stream=stream)
  bar.set_results(1.5, 20.0)
  bar.update(50, force=True)
  bar.close()
  line = stream.getvalue().splitlines()[0]
  assert '50/100 samples' in line and 'return 1.5' in line
  assert 'ep len 20' in line
  assert progress.format_duration(3725) == '1h02m'
  assert progress.format_duration(float('inf')) == '?'


def test_learning_curve_png(tmp_path):
  csv_path = str(tmp_path / 'metrics.csv')
  log = loggers.CSVLogger(csv_path)
  for i in range(3):
    log.write({'samples': i * 10, 'episode_return': float(i),
               'episode_length': 5.0})
  log.close()
  png = str(tmp_path / 'curve.png')
  plotting.plot_learning_curve(csv_path, png, 'test')
  with open(png, 'rb') as f:
    assert f.read(8) == b'\x89PNG\r\n\x1a\n'
  assert os.path.getsize(png) > 1000
