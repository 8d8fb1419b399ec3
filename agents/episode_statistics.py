"""What ended the episodes and what each reward term paid, over some steps.

The batched environments keep one of these per process: every step adds the
task's `reward_terms` (the reward split by term) and, on an episode's last
step, the task's `end_reason`. The training loop pops it once per
iteration and logs it, so a curriculum choice shows what it changed (more
`swing_load` ends, less `x_vel` paid...). Environments without a task that
exposes these (any plain dm_env) simply add nothing.
"""

import collections
from typing import Mapping, Optional


class EpisodeStatistics:
  """Sums of reward terms over steps, and counts of episode end reasons."""

  def __init__(self):
    self.steps = 0
    self.term_sums: dict[str, float] = collections.defaultdict(float)
    self.end_reasons: collections.Counter = collections.Counter()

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

  def merge(self, other: 'EpisodeStatistics') -> 'EpisodeStatistics':
    self.steps += other.steps
    for name, value in other.term_sums.items():
      self.term_sums[name] += value
    self.end_reasons.update(other.end_reasons)
    return self

  def summary(self) -> dict:
    """{'end_reasons': {reason: count}, 'reward_terms': {name: mean per step}}."""
    return {
        'end_reasons': dict(sorted(self.end_reasons.items())),
        'reward_terms': {name: total / self.steps
                         for name, total in self.term_sums.items()}
                        if self.steps else {},
    }
