"""What ended the episodes and what each reward term paid, over some steps.

The batched environments keep one of these per process: every step adds the
task's `reward_terms` (the reward split by term) and, on an episode's last
step, the task's `end_reason`. The training loop pops it once per
iteration and logs it, so a curriculum choice shows what it changed (more
`swing_load` ends, less `x_vel` paid...). On a test apparatus it also
counts, per terrain and per difficulty bin (`DIFFICULTY_BINS` equal bins of
[0, 1]), the episodes that ended and those in which the robot crossed (the
task's `crossed`: the protocols' success). Environments without a task that
exposes these (any plain dm_env) simply add nothing.
"""

import collections
from typing import Mapping, Optional

DIFFICULTY_BINS = 5


class EpisodeStatistics:
  """Sums of reward terms over steps, and counts of episode end reasons."""

  def __init__(self):
    self.steps = 0
    self.term_sums: dict[str, float] = collections.defaultdict(float)
    self.end_reasons: collections.Counter = collections.Counter()
    # terrain -> [[episodes, crossed] per difficulty bin]
    self.crossings: dict = {}

  def record(self, env, timestep) -> None:
    """Adds one environment step; an auto-reset (FIRST) step is no transition."""
    if timestep.first():
      return
    task = getattr(env, 'task', None)
    terms: Optional[Mapping[str, float]] = getattr(task, 'reward_terms', None)
    if not terms:
      return
    self.steps += 1
    for name, value in terms.items():
      self.term_sums[name] += value
    if timestep.last():
      self.end_reasons[str(getattr(task, 'end_reason', None))] += 1
      crossed = getattr(task, 'crossed', None)
      if getattr(getattr(task, 'arena', None), 'geometry', None) is not None and crossed is not None:
        bins = self.crossings.setdefault(task.terrain_name,
                                         [[0, 0] for _ in range(DIFFICULTY_BINS)])
        b = min(int(float(task.difficulty) * DIFFICULTY_BINS), DIFFICULTY_BINS - 1)
        bins[b][0] += 1
        bins[b][1] += int(bool(crossed))

  def merge(self, other: 'EpisodeStatistics') -> 'EpisodeStatistics':
    self.steps += other.steps
    for name, value in other.term_sums.items():
      self.term_sums[name] += value
    self.end_reasons.update(other.end_reasons)
    for terrain, bins in other.crossings.items():
      mine = self.crossings.setdefault(terrain, [[0, 0] for _ in range(DIFFICULTY_BINS)])
      for m, o in zip(mine, bins):
        m[0] += o[0]
        m[1] += o[1]
    return self

  def summary(self) -> dict:
    """{'end_reasons': {reason: count}, 'reward_terms': {name: mean per step},
    'success': {terrain: {'episodes', 'crossed', 'rate', 'bins': [[episodes,
    crossed] per difficulty bin]}} (apparatus terrains only)}."""
    success = {}
    for terrain, bins in sorted(self.crossings.items()):
      episodes, crossed = sum(b[0] for b in bins), sum(b[1] for b in bins)
      success[terrain] = {'episodes': episodes, 'crossed': crossed,
                          'rate': crossed / episodes if episodes else None,
                          'bins': [list(b) for b in bins]}
    return {
        'success': success,
        'end_reasons': dict(sorted(self.end_reasons.items())),
        'reward_terms': {name: total / self.steps
                         for name, total in self.term_sums.items()}
                        if self.steps else {},
    }
