"""Small pure-numpy dm_env tasks for the agent's tests (not a test module).

Both take `seed=` like `cassie_suite.load` and expose `random_state`, so the
batched environments can re-seed them in place.
"""

import collections
import types

import dm_env
from dm_env import specs
import numpy as np


class PointMass(dm_env.Environment):
  """Move a point to a goal in the plane: first-order dynamics, 2-D action.

  The observation is the position and the goal (both 2-D, in an OrderedDict).
  Each step moves the point by 0.1 * clip(action, -1, 1) and pays
  1 - |position - goal| (at most 1). Leaving the box |x| <= 2 ends the
  episode with discount 0 (termination); after `time_limit` steps it ends
  with discount 1 (truncation). A random policy earns about 10 per episode of
  40 steps, a good one about 35. The task is mirror symmetric in the first
  axis, and says so through `mirror_maps()`.
  """

  def __init__(self, seed=0, time_limit=40):
    self.random_state = np.random.RandomState(seed)
    self._time_limit = time_limit
    self._position = self._goal = None
    self._t = 0
    self._done = True

  def _observation(self):
    return collections.OrderedDict(position=self._position.astype(np.float32),
                                   goal=self._goal.astype(np.float32))

  def reset(self):
    self._position = self.random_state.uniform(-1, 1, size=2)
    self._goal = self.random_state.uniform(-1, 1, size=2)
    self._t = 0
    self._done = False
    return dm_env.restart(self._observation())

  def step(self, action):
    if self._done:
      return self.reset()
    self._position = self._position + 0.1 * np.clip(action, -1, 1)
    self._t += 1
    reward = 1.0 - float(np.linalg.norm(self._position - self._goal))
    if np.any(np.abs(self._position) > 2):
      self._done = True
      return dm_env.termination(reward, self._observation())
    if self._t >= self._time_limit:
      self._done = True
      return dm_env.truncation(reward, self._observation())
    return dm_env.transition(reward, self._observation())

  def observation_spec(self):
    return collections.OrderedDict(
        position=specs.Array((2,), np.float32, 'position'),
        goal=specs.Array((2,), np.float32, 'goal'))

  def action_spec(self):
    return specs.Array((2,), np.float32, 'action')

  def mirror_maps(self):
    return types.SimpleNamespace(
        obs_perm=np.arange(4), obs_sign=np.array([-1, 1, -1, 1], np.float32),
        act_perm=np.arange(2), act_sign=np.array([-1, 1], np.float32))


class CurriculumPointMass(PointMass):
  """PointMass whose goals spread out with a level, moved by each episode's
  end as the walking task's difficulty curriculum moves: recorded at the next
  reset (+0.1 after a time-out, -0.05 after leaving the box, held for an
  episode cut short), and carried over a resume by `curriculum_state`.
  Episodes of 10 steps, so that a rollout of 32 holds several."""

  def __init__(self, seed=0, time_limit=10):
    super().__init__(seed, time_limit)
    self.level, self._begun, self._left = 0.0, False, False

  def reset(self):
    if self._begun:
      if self._t >= self._time_limit:
        self.level = min(1.0, self.level + 0.1)
      elif self._left:
        self.level = max(0.0, self.level - 0.05)
    self._begun, self._left = True, False
    timestep = super().reset()
    self._goal = self._goal * (1.0 + self.level)
    return timestep._replace(observation=self._observation())

  def step(self, action):
    timestep = super().step(action)
    self._left = self._left or (timestep.last() and timestep.discount == 0.0)
    return timestep

  def curriculum_state(self):
    return {"level": self.level,
            "pending": [self._t >= self._time_limit, self._left] if self._begun else None}

  def restore_curriculum(self, state):
    self.level = state["level"]
    if state["pending"] is not None:
      self._begun = True
      self._t = self._time_limit if state["pending"][0] else 0
      self._left = state["pending"][1]


class CueRecall(dm_env.Environment):
  """Recall a cue after `delay` steps: a memory task.

  The first observation shows a cue of +1 or -1; the next `delay - 1` show
  nothing; then a query flag asks for the cue. The action taken on the query
  step is paid 1 - min((a - cue)^2, 2) and the episode terminates. A
  feed-forward policy sees the same (empty) observation at the query whatever
  the cue, so its best is a = 0: reward 0. A policy that remembers earns 1.
  """

  def __init__(self, seed=0, delay=6):
    self.random_state = np.random.RandomState(seed)
    self._delay = delay
    self._cue = 0.0
    self._t = 0
    self._done = True

  def _observation(self, cue, query):
    return collections.OrderedDict(
        cue=np.array([cue], np.float32), query=np.array([query], np.float32))

  def reset(self):
    self._cue = float(self.random_state.choice([-1.0, 1.0]))
    self._t = 0
    self._done = False
    return dm_env.restart(self._observation(self._cue, 0.0))

  def step(self, action):
    if self._done:
      return self.reset()
    if self._t == self._delay:
      self._done = True
      error = float(np.asarray(action).ravel()[0]) - self._cue
      return dm_env.termination(1.0 - min(error ** 2, 2.0),
                                self._observation(0.0, 0.0))
    self._t += 1
    return dm_env.transition(
        0.0, self._observation(0.0, float(self._t == self._delay)))

  def observation_spec(self):
    return collections.OrderedDict(cue=specs.Array((1,), np.float32, 'cue'),
                                   query=specs.Array((1,), np.float32, 'query'))

  def action_spec(self):
    return specs.Array((1,), np.float32, 'action')


class TaskTelling(dm_env.Environment):
  """Episodes of 3 steps whose `task` tells its reward terms and end reason.

  Step k of an episode (1, 2, 3) pays terms {"const": 1, "step": k}; the
  episode ends on step 3 with end reason "fell" when the action is
  negative, else "time_limit".
  """

  class _Task:
    reward_terms = {}
    end_reason = None

  def __init__(self, seed=0):
    self.random_state = np.random.RandomState(seed)
    self.task = self._Task()
    self._t = 0
    self._done = True

  def reset(self):
    self._t, self._done = 0, False
    self.task.reward_terms, self.task.end_reason = {}, None
    return dm_env.restart(np.zeros(1, np.float32))

  def step(self, action):
    if self._done:
      return self.reset()
    self._t += 1
    self.task.reward_terms = {"const": 1.0, "step": float(self._t)}
    if self._t == 3:
      self._done = True
      self.task.end_reason = "fell" if float(np.asarray(action).ravel()[0]) < 0 else "time_limit"
      return dm_env.termination(1.0 + self._t, np.zeros(1, np.float32))
    return dm_env.transition(1.0 + self._t, np.zeros(1, np.float32))

  def observation_spec(self):
    return specs.Array((1,), np.float32, 'x')

  def action_spec(self):
    return specs.Array((1,), np.float32, 'action')


def tiny_config(**overrides):
  """A PPOConfig small enough to compile and train in seconds on CPU."""
  # pylint: disable=g-import-not-at-top
  from agents.ppo import config as config_lib
  values = dict(hidden_sizes=(16,), critic_hidden_sizes=(16,), num_envs=4,
                rollout_length=64, sequence_length=16, num_minibatches=2,
                num_epochs=2, learning_rate=1e-3, critic_learning_rate=1e-3,
                max_grad_norm=0.5, init_std=0.3, target_kl=None)
  values.update(overrides)
  return config_lib.PPOConfig(**values)


def train_iterations(factory, config, iterations, seed=0):
  """Trains in-process for some iterations; returns (agent, loop results)."""
  from agents.training import environment_loop  # pylint: disable=g-import-not-at-top
  from agents.ppo import mirror
  from agents.training import vector_env
  from agents.ppo import agent as agent_lib
  envs = vector_env.InProcessEnvironments(
      factory, vector_env.environment_seeds(seed, 0, config.num_envs))
  agent = agent_lib.make_agent(config, envs.observation_size, envs.action_size,
                               seed, mirror.mirror_maps_of(factory(seed=0)))
  loop = environment_loop.EnvironmentLoop(envs, agent)
  results = []
  for iteration in range(iterations):
    result = loop.run(config.rollout_length, vector_env.environment_seeds(
        seed, iteration, config.num_envs))
    result.update(agent.last_metrics)
    results.append(result)
  return agent, results


class PrivilegedPointMass(PointMass):
  """PointMass whose observation ends with `privileged`: the offset to the
  goal, which an asymmetric critic reads and the actor does not."""

  def _observation(self):
    observation = super()._observation()
    observation['privileged'] = (self._goal - self._position).astype(np.float32)
    return observation

  def observation_spec(self):
    spec = super().observation_spec()
    spec['privileged'] = specs.Array((2,), np.float32, 'privileged')
    return spec

  def mirror_maps(self):
    return types.SimpleNamespace(
        obs_perm=np.arange(6), obs_sign=np.array([-1, 1, -1, 1, -1, 1], np.float32),
        act_perm=np.arange(2), act_sign=np.array([-1, 1], np.float32))
