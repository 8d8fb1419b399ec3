"""A dependency-free progress bar for training runs.

On a terminal it redraws one line in place; into a file or pipe it writes a
plain line at most every `plain_interval` seconds, so logs stay readable.
"""

import sys
import time


def format_duration(seconds: float) -> str:
  if seconds != seconds or seconds == float('inf'):  # NaN or unknown.
    return '?'
  seconds = int(round(seconds))
  hours, rest = divmod(seconds, 3600)
  minutes, seconds = divmod(rest, 60)
  return f'{hours}h{minutes:02d}m' if hours else f'{minutes}m{seconds:02d}s'


class ProgressBar:
  """Samples done out of a total, with return, length, rate and time left."""

  def __init__(self, total: int, initial: int = 0, stream=None, width: int = 24,
               refresh: float = 0.5, plain_interval: float = 30.0):
    self._total = max(int(total), 1)
    self._stream = stream or sys.stderr
    self._width = width
    self._refresh = refresh
    self._plain_interval = plain_interval
    self._interactive = (hasattr(self._stream, 'isatty')
                         and self._stream.isatty())
    self._origin = (time.perf_counter(), initial)  # Where the rate counts from.
    self._origin_moved = False
    self._last_draw = -float('inf')
    self._samples = initial
    self._fields = {'return': float('nan'), 'length': float('nan')}

  def set_results(self, episode_return: float, episode_length: float) -> None:
    self._fields = {'return': episode_return, 'length': episode_length}

  def update(self, samples: int, force: bool = False) -> None:
    """Redraws (at most every `refresh` seconds unless forced).

    The trainer forces a redraw at the end of each iteration. After the
    first, the rate counts from there: the first iteration includes the JIT
    compilation and would make the time left far too long.
    """
    self._samples = samples
    now = time.perf_counter()
    interval = self._refresh if self._interactive else self._plain_interval
    if force or now - self._last_draw >= interval:
      self._last_draw = now
      self._draw(now, force)
    if force and not self._origin_moved and samples > self._origin[1]:
      self._origin, self._origin_moved = (now, samples), True

  def _draw(self, now, forced):
    origin_time, origin_samples = self._origin
    elapsed = now - origin_time
    rate = (self._samples - origin_samples) / elapsed if elapsed > 0 else 0.0
    left = (self._total - self._samples) / rate if rate > 0 else float('inf')
    rate_text = f'{rate:,.0f} samples/s'
    if not self._origin_moved and not forced:
      # Inside the first iteration (compiling): no honest estimate yet.
      rate_text, left = '? samples/s', float('inf')
    fraction = min(self._samples / self._total, 1.0)
    filled = int(round(fraction * self._width))
    bar = '#' * filled + '.' * (self._width - filled)
    text = (f'[{bar}] {self._samples:,}/{self._total:,} samples | '
            f'return {self._fields["return"]:.3g} | '
            f'ep len {self._fields["length"]:.3g} | {rate_text} | '
            f'left {format_duration(left)}')
    if self._interactive:
      self._stream.write('\r' + text + '\x1b[K')
    else:
      self._stream.write(text + '\n')
    self._stream.flush()

  def close(self) -> None:
    self.update(self._samples, force=True)
    if self._interactive:
      self._stream.write('\n')
      self._stream.flush()
