"""The study's training regimens (its Table I) as data.

Each regimen gives the terrain frequencies of its episodes; every episode
draws its terrain from them and its difficulty from U[0, 1]. Standard
terrains are walked under the standard command range, test apparatus under
the fixed test command (0.8 m/s straight ahead). The combined row as
printed sums to 102%; we use half the standard mix, 17.5% blocks and 17.5%
stairs, so it sums to 100%.
"""
import dataclasses
import types

from cassie_suite.arenas import APPARATUS

TEST_COMMAND = (0.8, 0.0, 0.0)
DIFFICULTY_RANGE = (0.0, 1.0)


@dataclasses.dataclass(frozen=True)
class Regimen:
  name: str
  frequencies: types.MappingProxyType  # terrain -> probability, summing to 1
  iterations: int                      # the study's training length (PPO iterations)

  def command_for(self, terrain):
    """Fixed command for this terrain, or None for the standard command range."""
    return TEST_COMMAND if terrain in APPARATUS else None

  @property
  def terrains(self):
    return tuple(t for t, p in self.frequencies.items() if p > 0)

  def probabilities(self):
    return tuple(self.frequencies[t] for t in self.terrains)


def _regimen(name, iterations, **freq):
  total = sum(freq.values())
  if abs(total - 1.0) > 1e-9:
    raise ValueError(f"regimen {name!r} frequencies sum to {total}, not 1")
  return Regimen(name, types.MappingProxyType(dict(freq)), iterations)


REGIMENS = {
    "standard": _regimen("standard", 110_000, flat=0.03, hills=0.07, ridges=0.20,
                         blocks=0.35, stairs=0.35),
    "multi": _regimen("multi", 110_000, slope=0.25, dropoff=0.25, bridge=0.25, gap=0.25),
    "combined": _regimen("combined", 110_000, flat=0.015, hills=0.035, ridges=0.10,
                         blocks=0.175, stairs=0.175, slope=0.125, dropoff=0.125,
                         bridge=0.125, gap=0.125),
    "single_slopes": _regimen("single_slopes", 20_000, slope=1.0),
    "single_dropoffs": _regimen("single_dropoffs", 20_000, dropoff=1.0),
    "single_gaps": _regimen("single_gaps", 20_000, gap=1.0),
    "single_bridges": _regimen("single_bridges", 20_000, bridge=1.0),
}

# Task name -> regimen name.
VISUAL_TASKS = {f"visual_{name}": name for name in REGIMENS}
# The study's future work: the multi-test regimen with the speed command
# relaxed (slowing down is free: the task option `slow_down_free`).
RELAXED_TASKS = {"visual_multi_relaxed": "multi"}
VISUAL_TASKS.update(RELAXED_TASKS)
