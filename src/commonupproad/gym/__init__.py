"""A gymnasium environment for a PlanningTask: ``PlanningEnv``, wrappers, policy adapters, rollouts.

``PlanningEnv(game)`` steps the timed game one period per action (see
``commonupproad.gym.env`` for the observation layout and the rewards);
``PermissivePolicy`` / ``StrategyPolicy`` drive it with a synthesised strategy
through the exact fixed-point observation ``env.fixed_point_observation()``.
"""
from .env import (NO_ACTION, FixedPointObservation, PermissivePolicy, PlanningEnv, RandomPolicy, Rollout, Shield,
                  StrategyPolicy, rollout)

__all__ = ["NO_ACTION", "FixedPointObservation", "PermissivePolicy", "PlanningEnv", "RandomPolicy", "Rollout",
           "Shield", "StrategyPolicy", "rollout"]
