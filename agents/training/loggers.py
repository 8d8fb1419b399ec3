"""Loggers: terminal, CSV, and a dispatcher that writes to several."""

import abc
import csv
import math
import os
import sys
from typing import Any, Mapping, Sequence


class Logger(abc.ABC):

  @abc.abstractmethod
  def write(self, values: Mapping[str, Any]) -> None:
    """Records one row of values."""

  def close(self) -> None:
    pass


def _format(value: Any) -> str:
  if isinstance(value, float):
    tiny_or_huge = abs(value) >= 1e4 or abs(value) < 1e-3
    if math.isfinite(value) and value != 0 and tiny_or_huge:
      return f'{value:.3e}'
    return f'{value:.4g}'
  return str(value)


class TerminalLogger(Logger):
  """Writes `label | key = value | ...` lines."""

  def __init__(self, label: str = '', stream=None):
    self._label = label
    self._stream = stream or sys.stdout

  def write(self, values):
    body = ' | '.join(f'{k} = {_format(v)}' for k, v in values.items())
    prefix = f'[{self._label}] ' if self._label else ''
    print(prefix + body, file=self._stream, flush=True)


class CSVLogger(Logger):
  """Appends rows to a CSV file, flushing each so a crash loses nothing.

  The columns are fixed by the first row written (or by the header of an
  existing file, when appending to a resumed run); later keys that are new
  are refused loudly rather than silently dropped.
  """

  def __init__(self, path: str, fields: Sequence[str] | None = None):
    self.path = path
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    self._fields = list(fields) if fields else None
    if os.path.exists(path) and os.path.getsize(path) > 0:
      with open(path, newline='') as f:
        self._fields = next(csv.reader(f))
    self._file = open(path, 'a', newline='')
    self._writer = None

  def write(self, values):
    if self._fields is None:
      self._fields = list(values)
    if self._writer is None:
      self._writer = csv.DictWriter(self._file, fieldnames=self._fields)
      if self._file.tell() == 0:
        self._writer.writeheader()
    unknown = set(values) - set(self._fields)
    if unknown:
      raise ValueError(f'{self.path}: columns {sorted(unknown)} not in header')
    self._writer.writerow(dict(values))
    self._file.flush()

  def close(self):
    self._file.close()


class Dispatcher(Logger):
  """Writes every row to each of several loggers."""

  def __init__(self, loggers: Sequence[Logger]):
    self._loggers = list(loggers)

  def write(self, values):
    for logger in self._loggers:
      logger.write(values)

  def close(self):
    for logger in self._loggers:
      logger.close()


class NoOpLogger(Logger):

  def write(self, values):
    pass


def read_csv(path: str) -> list[dict[str, str]]:
  with open(path, newline='') as f:
    return list(csv.DictReader(f))
