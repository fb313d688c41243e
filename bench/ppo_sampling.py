"""PPO samples/s: the batched SB3 VecEnv over the core vs SB3's DummyVecEnv of gymnasium.make envs.

    python bench/ppo_sampling.py                     # 16 lanes, 16384 PPO steps each way
    python bench/ppo_sampling.py --n-envs 64 --timesteps 32768

For each way it runs ``PPO("MlpPolicy", env).learn`` and reports
* sampling: samples per second of PPO's rollout collection (policy forward + env step +
  buffer), the part the VecEnv decides;
* end to end: samples per second of the whole ``learn`` (with the gradient updates, which
  are the same work both ways);
* env only: steps per second of the bare VecEnv with constant actions.
The last line is ``batched_samples_per_s=<f> dummy_samples_per_s=<f> ratio=<f>`` (sampling).
Figures are printed, never asserted; the machine is shared, so repeat before trusting a digit.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch
import tyro
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from assistive_arm_gym.evaluation.profiles import profile_weights
from assistive_arm_gym.rl.ppo import make_vec_env


class RolloutTimer(BaseCallback):
    """Wall clock spent collecting rollouts (between rollout start and end)."""

    def __init__(self):
        super().__init__()
        self.seconds = 0.0
        self._t = 0.0

    def _on_rollout_start(self) -> None:
        self._t = time.perf_counter()

    def _on_rollout_end(self) -> None:
        self.seconds += time.perf_counter() - self._t

    def _on_step(self) -> bool:
        return True


def env_only(kind: str, n_envs: int, steps: int, weights) -> float:
    env = make_vec_env(kind, n_envs, weights, seed=0)
    env.reset()
    actions = np.full((n_envs, 3), 0.3, dtype=np.float32)
    t = time.perf_counter()
    for _ in range(steps):
        env.step(actions)
    dt = time.perf_counter() - t
    env.close()
    return n_envs * steps / dt


def ppo_rates(kind: str, n_envs: int, n_steps: int, timesteps: int, weights) -> tuple[float, float]:
    env = make_vec_env(kind, n_envs, weights, seed=0)
    model = PPO("MlpPolicy", env, n_steps=n_steps, seed=0, device="cpu", verbose=0)
    timer = RolloutTimer()
    t = time.perf_counter()
    model.learn(total_timesteps=timesteps, callback=timer)
    total = time.perf_counter() - t
    env.close()
    return model.num_timesteps / timer.seconds, model.num_timesteps / total


@dataclass(frozen=True)
class SamplingBench:
    """PPO samples/s: the batched SB3 VecEnv over the core vs SB3's DummyVecEnv of gymnasium.make envs."""

    n_envs: int = 16
    """Lanes."""
    n_steps: int = 0
    """PPO steps per lane per rollout (0: 2048 / n_envs)."""
    timesteps: int = 16384
    """PPO steps per way."""
    profile: str = "balanced"
    """Task profile of the reward."""
    torch_threads: int = 1
    """Torch CPU threads."""

    def __post_init__(self) -> None:
        if self.n_envs < 1 or self.timesteps < 1 or self.n_steps < 0:
            raise ValueError("--n-envs and --timesteps must be >= 1, --n-steps >= 0")


def main(argv: list[str] | None = None) -> None:
    args = tyro.cli(SamplingBench, args=argv, description=__doc__)
    torch.set_num_threads(args.torch_threads)
    n_steps = args.n_steps or max(2048 // args.n_envs, 8)
    weights = profile_weights(args.profile)
    print(
        f"{args.n_envs} lanes, rollouts of {args.n_envs} x {n_steps}, {args.timesteps} PPO steps per way, "
        f"torch threads {args.torch_threads}"
    )
    rates = {}
    for kind in ("batched", "dummy"):
        raw = env_only(kind, args.n_envs, max(2000 // args.n_envs, 50), weights)
        sampling, end_to_end = ppo_rates(kind, args.n_envs, n_steps, args.timesteps, weights)
        rates[kind] = sampling
        print(
            f"{kind:8s} env only {raw:10.0f} steps/s | PPO sampling {sampling:8.0f} samples/s | "
            f"PPO end to end {end_to_end:7.0f} samples/s"
        )
    print(
        f"batched_samples_per_s={rates['batched']:.1f} dummy_samples_per_s={rates['dummy']:.1f} "
        f"ratio={rates['batched'] / rates['dummy']:.2f}"
    )


if __name__ == "__main__":
    main()
