"""A counter of steps, episodes and iterations (Acme's, without the tree)."""

import threading


class Counter:
  """Accumulates named counts; thread-safe so a logger may read it anytime."""

  def __init__(self, initial: dict[str, float] | None = None):
    self._counts = dict(initial or {})
    self._lock = threading.Lock()

  def increment(self, **deltas: float) -> dict[str, float]:
    with self._lock:
      for key, delta in deltas.items():
        self._counts[key] = self._counts.get(key, 0) + delta
      return dict(self._counts)

  def get_counts(self) -> dict[str, float]:
    with self._lock:
      return dict(self._counts)
