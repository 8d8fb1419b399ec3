"""Recurrent PPO: config, losses, rollouts, learner, actor, agent."""
