"""The reinforcement-learning baseline: an SB3 VecEnv over the batched core, PPO training, the
PPO run directory.

``sb3_vec`` is the SB3 ``VecEnv`` over the core, ``ppo`` the training and safe loading of
policies, ``capql`` morl-baselines' CAPQL (the multi-objective RL peer, ``[morl]`` extra), ``baseline`` a
whole RL run (one policy per profile and seed).
"""

from .baseline import BaselineConfig, run_baseline
from .ppo import VEC_KINDS, TrainResult, load_ppo_policy, load_rl_policy, make_vec_env, sb3_policy, train_ppo
from .sb3_vec import ReachVecEnv

__all__ = [
    "BaselineConfig",
    "run_baseline",
    "VEC_KINDS",
    "TrainResult",
    "load_ppo_policy",
    "load_rl_policy",
    "make_vec_env",
    "sb3_policy",
    "train_ppo",
    "ReachVecEnv",
]
