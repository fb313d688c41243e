"""The reinforcement-learning baseline: an SB3 VecEnv over the batched core, PPO and CAPQL
training, the RL run directory.

``sb3_vec`` is the SB3 ``VecEnv`` over the core, ``ppo`` the PPO training, ``capql``
morl-baselines' CAPQL (the multi-objective RL peer, ``[morl]`` extra), ``config`` a run's
settings, ``runner`` a whole RL run (one policy per profile and seed); the command line is
:mod:`assistive_arm_gym.commands.rl`. Stored models are loaded as policies by
:mod:`assistive_arm_gym.policies.rl` (re-exported here).
"""

from ..policies.rl import load_ppo_policy, load_rl_policy, sb3_policy
from .config import BaselineConfig
from .ppo import VEC_KINDS, TrainResult, make_vec_env, train_ppo
from .runner import run_baseline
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
