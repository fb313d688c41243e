"""PPO on the scalarised reach env (SB3 as it comes): vec envs, training, loading policies safely."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import core
from ..arm import ArmSpec
from ..core import MAX_EPISODE_STEPS, ReachConfig
from ..evaluator import Policy

__all__ = ["VEC_KINDS", "make_vec_env", "TrainResult", "train_ppo", "sb3_policy", "load_ppo_policy"]

VEC_KINDS = ("batched", "dummy")
"""``"batched"``: :class:`~assistive_arm_gym.sb3_vec.ReachVecEnv` over the core;
``"dummy"``: SB3's ``DummyVecEnv`` of ``gymnasium.make`` envs, one Python env per lane."""


# ---- environments -------------------------------------------------------------------------
def make_vec_env(kind: str, n_envs: int, weights: Sequence[float] | np.ndarray, seed: int | None = None, **env_kwargs):
    """An SB3 VecEnv of ``n_envs`` scalarised reach envs, under SB3's ``VecMonitor``.

    ``env_kwargs`` are ``AssistiveArmReachEnv``'s (``obs_mode``, ``goal_tolerance``, ...).
    Both kinds give the same observations, rewards and dones for the same seed.
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecMonitor

    if kind not in VEC_KINDS:
        raise ValueError(f"vec env kind must be one of {VEC_KINDS}, got {kind!r}")
    if not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
        raise ValueError(f"n_envs must be a positive int, got {n_envs!r}")
    venv: VecEnv
    if kind == "batched":
        from .sb3_vec import ReachVecEnv

        venv = ReachVecEnv(int(n_envs), weights, MAX_EPISODE_STEPS, **env_kwargs)
    else:
        import gymnasium as gym

        from ..wrappers import scalarize

        def make():
            # The passive checker only repeats check_env's warnings, once per lane.
            return scalarize(gym.make("AssistiveArmReach-v0", disable_env_checker=True, **env_kwargs), weights)

        venv = DummyVecEnv([make for _ in range(int(n_envs))])
    if seed is not None:
        venv.seed(seed)
    return VecMonitor(venv)


# ---- training -----------------------------------------------------------------------------
@dataclass
class TrainResult:
    """One PPO run: the model, what it cost, why it stopped and one history row per rollout."""

    model: Any
    env_steps: int
    wall_clock_s: float
    stopped_by: str
    history: list[dict] = field(default_factory=list)


def _budget_callback(budget_s: float | None, progress: Callable[[int], None] | None, history: list, t0: float):
    from stable_baselines3.common.callbacks import BaseCallback

    class Budget(BaseCallback):
        """Stops learning when the wall-clock budget is spent; logs a history row per rollout."""

        def __init__(self):
            super().__init__()
            self.out_of_time = False
            self._reported = 0

        def _on_step(self) -> bool:
            if budget_s is not None and time.perf_counter() - t0 >= budget_s:
                self.out_of_time = True
                return False
            return True

        def _report(self) -> None:
            if progress is not None:
                progress(self.model.num_timesteps - self._reported)
            self._reported = self.model.num_timesteps

        def _on_rollout_end(self) -> None:
            m = self.model
            eps = list(m.ep_info_buffer or [])
            successes = list(m.ep_success_buffer or [])
            history.append(
                {
                    "iteration": len(history) + 1,
                    "env_steps": m.num_timesteps,
                    "wall_clock_s": round(time.perf_counter() - t0, 3),
                    "episodes": len(eps),
                    "ep_rew_mean": float(np.mean([e["r"] for e in eps])) if eps else float("nan"),
                    "ep_len_mean": float(np.mean([e["l"] for e in eps])) if eps else float("nan"),
                    "success_rate": float(np.mean(successes)) if successes else float("nan"),
                }
            )
            self._report()

        def _on_training_end(self) -> None:
            self._report()

    return Budget()


def train_ppo(
    weights: Sequence[float] | np.ndarray,
    total_timesteps: int,
    budget_s: float | None = None,
    n_envs: int = 16,
    n_steps: int = 128,
    vec: str = "batched",
    seed: int = 0,
    ppo_kwargs: dict | None = None,
    env_kwargs: dict | None = None,
    tensorboard_log: str | Path | None = None,
    tb_log_name: str = "PPO",
    progress: Callable[[int], None] | None = None,
) -> TrainResult:
    """Train ``PPO("MlpPolicy", env)`` on the env scalarised with ``weights``.

    Stops after ``total_timesteps`` env steps or ``budget_s`` seconds of wall clock,
    whichever comes first (a rollout cut short by the budget is dropped, as SB3 does, but
    its steps are counted: they were spent). ``ppo_kwargs`` go to ``PPO`` unchanged
    (SB3's defaults otherwise); ``n_steps`` is per lane, so a rollout holds
    ``n_envs * n_steps`` samples (16 x 128 = SB3's default 2048). ``progress(n)`` is called
    with the number of new env steps after every rollout.
    """
    from stable_baselines3 import PPO

    if not isinstance(total_timesteps, (int, np.integer)) or total_timesteps < 1:
        raise ValueError(f"total_timesteps must be a positive int, got {total_timesteps!r}")
    if budget_s is not None and not budget_s > 0:
        raise ValueError(f"budget_s must be positive seconds or None, got {budget_s!r}")
    kwargs = dict(ppo_kwargs or {})
    for reserved in ("env", "policy", "n_steps", "seed", "tensorboard_log"):
        if reserved in kwargs:
            raise ValueError(f"ppo_kwargs may not set {reserved!r}; it has its own argument")
    t0 = time.perf_counter()
    env = make_vec_env(vec, n_envs, weights, seed, **(env_kwargs or {}))
    model = PPO(
        "MlpPolicy",
        env,
        n_steps=n_steps,
        seed=seed,
        tensorboard_log=None if tensorboard_log is None else str(tensorboard_log),
        device="cpu",
        verbose=0,
        **kwargs,
    )
    history: list[dict] = []
    callback = _budget_callback(budget_s, progress, history, t0)
    model.learn(total_timesteps=int(total_timesteps), callback=callback, tb_log_name=tb_log_name)
    env.close()
    return TrainResult(
        model, int(model.num_timesteps), time.perf_counter() - t0, "budget" if callback.out_of_time else "timesteps", history
    )


# ---- policies and their evaluation ---------------------------------------------------------
def sb3_policy(policy, name: str, obs_mode: str) -> Policy:
    """Wrap an SB3 model or policy: its deterministic action (the Gaussian's mean, clipped)."""
    expected = core.obs_dim(obs_mode)
    shape = policy.observation_space.shape
    if shape != (expected,):
        raise ValueError(f"policy {name!r} takes observations of shape {shape}, obs_mode {obs_mode!r} gives ({expected},)")
    return Policy(name, obs_mode, lambda obs: policy.predict(obs, deterministic=True)[0])


def load_ppo_policy(
    path: str | Path, obs_mode: str | None = None, spec: ArmSpec | None = None, name: str | None = None
) -> Policy:
    """The deterministic ``MlpPolicy`` of an SB3 PPO zip as a :class:`Policy`, without unpickling.

    ``PPO.load`` would cloudpickle-load the zip's ``data``; this reads only the weights
    (torch ``weights_only=True``) into SB3's default ``ActorCriticPolicy`` built for this
    env's spaces, so a zip from elsewhere cannot run code. ``obs_mode`` defaults to the one
    the network's input size says. Raises ``ValueError`` if the weights do not fit (another
    observation mode, a custom net_arch).
    """
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.save_util import load_from_zip_file

    from ..envs.reach_env import make_spaces

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such PPO model file")
    try:
        _, params, _ = load_from_zip_file(path, load_data=False, device="cpu")
    except Exception as exc:  # zipfile, torch and SB3 each raise their own
        raise ValueError(f"{path}: not a readable SB3 model zip ({exc})") from None
    state = (params or {}).get("policy")
    if not isinstance(state, dict):
        raise ValueError(f"{path}: SB3 zip without policy weights")
    if obs_mode is None:
        first = state.get("mlp_extractor.policy_net.0.weight")
        sizes = {core.obs_dim(m): m for m in core.OBS_MODES}
        if first is None or first.shape[1] not in sizes:
            raise ValueError(f"{path}: cannot tell the observation mode from the weights; pass obs_mode")
        obs_mode = sizes[first.shape[1]]
    obs_space, act_space, _ = make_spaces(ReachConfig(obs_mode=obs_mode, spec=spec or ArmSpec()))
    policy = ActorCriticPolicy(obs_space, act_space, lambda _: 0.0)
    try:
        policy.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise ValueError(f"{path}: weights do not fit SB3's default MlpPolicy for obs_mode {obs_mode!r} ({exc})") from None
    policy.set_training_mode(False)
    return sb3_policy(policy, name or path.stem, obs_mode)
