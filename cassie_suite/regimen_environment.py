"""One dm_env over a regimen's terrains: each episode on a terrain drawn from it.

A composer Environment holds one arena, and recompiling the MJCF when the
terrain changes would cost more than a short episode. So a regimen keeps one
compiled walking environment per terrain (built on first use) and each
reset draws the terrain by the regimen's frequencies; the terrain's own
difficulty and layout are then drawn by that environment, in place.

Wrappers see the current terrain's composer environment as `env` (the name
dm_env wrappers give what they wrap), with its `physics` and
`control_timestep()`: Gymnasium's `shimmy.DmControlCompatibilityV0` finds
the environment's type through it. Its seeded `reset(seed=N)` replaces
`_random_state` (composer's name for an environment's RandomState), which
here reseeds the whole regimen (`reseed`), so seeded resets replay.
"""
import dm_env
import numpy as np


class RegimenEnvironment(dm_env.Environment):
  """Episodes on terrains drawn from `regimen`; `make(terrain, seed)` builds each."""

  def __init__(self, regimen, make, seed=None):
    self._regimen = regimen
    self._make = make
    self._envs = {}
    self.reseed(seed)

  def reseed(self, seed):
    """Puts the environment in the state `RegimenEnvironment(..., seed)` starts in.

    Environments already built are reseeded in place (no recompile).
    """
    seq = np.random.SeedSequence(seed)
    draw_seed, *terrain_seeds = seq.spawn(1 + len(self._regimen.terrains))
    self._draws = np.random.RandomState(draw_seed.generate_state(1)[0])
    self._seeds = {t: int(s.generate_state(1)[0])
                   for t, s in zip(self._regimen.terrains, terrain_seeds)}
    for terrain, env in self._envs.items():
      env.random_state.seed(self._seeds[terrain])
    self._current = self._terrain_env(self._regimen.terrains[0])
    self._reset_next_step = True

  def _terrain_env(self, terrain):
    if terrain not in self._envs:
      self._envs[terrain] = self._make(terrain, self._seeds[terrain])
    return self._envs[terrain]

  @property
  def _random_state(self):
    """The RandomState that draws each episode's terrain."""
    return self._draws

  @_random_state.setter
  def _random_state(self, random_state):
    # A wrapper that seeds a composer environment by giving it a new
    # RandomState (shimmy's reset(seed=N)): reseed the regimen from it.
    self.reseed(int(random_state.randint(2**31)))

  @property
  def regimen(self):
    return self._regimen

  @property
  def current(self):
    """The terrain environment of the current episode."""
    return self._current

  @property
  def env(self):
    """The environment a wrapper sees under this one: `current`."""
    return self._current

  @property
  def task(self):
    return self._current.task

  @property
  def physics(self):
    return self._current.physics

  def control_timestep(self):
    return self._current.control_timestep()

  def reset(self):
    i = self._draws.choice(len(self._regimen.terrains), p=self._regimen.probabilities())
    self._current = self._terrain_env(self._regimen.terrains[i])
    self._reset_next_step = False
    return self._current.reset()

  def step(self, action):
    if self._reset_next_step:
      return self.reset()
    ts = self._current.step(action)
    self._reset_next_step = ts.last()
    return ts

  def observation_spec(self):
    return self._current.observation_spec()

  def action_spec(self):
    return self._current.action_spec()

  def reward_spec(self):
    return self._current.reward_spec()

  def discount_spec(self):
    return self._current.discount_spec()

  def curriculum_state(self):
    """{terrain: its environment's curriculum state} of the terrains built
    so far that have a curriculum; None if none has."""
    states = {t: env.curriculum_state() for t, env in self._envs.items()}
    states = {t: state for t, state in states.items() if state is not None}
    return states or None

  def restore_curriculum(self, state):
    """Puts back a `curriculum_state`, building the terrains it names."""
    for terrain, own in (state or {}).items():
      if terrain not in self._seeds:
        raise ValueError(f"a curriculum state for {terrain!r}, which {self._regimen.name} "
                         f"does not hold")
      self._terrain_env(terrain).restore_curriculum(own)

  def close(self):
    for env in self._envs.values():
      env.close()
