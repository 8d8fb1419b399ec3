"""An agent is an actor that learns: it runs the learner when a rollout is
full (Acme's `Agent`, without the replay machinery)."""

from typing import Any, Optional

import dm_env

from agents import core
from agents.ppo import mirror as mirror_lib
from agents.ppo import networks as networks_lib
from agents.ppo import acting
from agents.ppo import config as config_lib
from agents.ppo import learning


class PPOAgent(core.Actor):
  """Couples a `RolloutActor` with a `PPOLearner`."""

  def __init__(self, actor: acting.RolloutActor, learner: learning.PPOLearner):
    self.actor = actor
    self.learner = learner
    self.last_metrics: dict[str, float] = {}

  def observe_first(self, timestep: dm_env.TimeStep) -> None:
    self.actor.observe_first(timestep)

  def select_action(self, observation):
    return self.actor.select_action(observation)

  def observe(self, action, next_timestep: dm_env.TimeStep) -> None:
    self.actor.observe(action, next_timestep)

  def update(self, wait: bool = False) -> None:
    if self.actor.rollout_complete:
      self.last_metrics = self.learner.step(self.actor.take_rollout())
      self.actor.update(wait)


def make_agent(config: config_lib.PPOConfig, observation_size: int,
               action_size: int, seed: int,
               mirror_maps: Optional[mirror_lib.MirrorMaps] = None,
               blind: Optional[Any] = None,
               privileged_size: int = 0) -> PPOAgent:
  """Builds networks, learner and actor for a batch of `config.num_envs`.

  With a frozen `blind` controller (`agents.controllers.residual.FrozenBlind`) the
  networks learn a residual on it: the actor's output layer starts at zero
  and the actor adds the blind controller's action to it. With a
  `privileged_size`, the observation ends with that many values only the
  critic reads (an asymmetric critic).
  """
  config.validate()
  if mirror_maps is not None:
    mirror_maps.validate(observation_size + privileged_size, action_size)
  networks = networks_lib.make_networks(observation_size, action_size, config,
                                        residual=blind is not None,
                                        privileged_size=privileged_size)
  learner = learning.PPOLearner(networks, config, seed, mirror_maps)
  actor = acting.RolloutActor(
      networks, config, learner, learner.zero_state, config.num_envs, seed,
      mirror_maps if learner.uses_mirror else None, blind)
  return PPOAgent(actor, learner)
