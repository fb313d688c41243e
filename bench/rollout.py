"""Throughput of the population evaluator against the loop a user would write.

    python bench/rollout.py                 # P=1400 controllers x K=8 tasks x 200 steps
    python bench/rollout.py --P 200 --K 4 --naive-seconds 1

batched: ``evaluate_population(weights, tasks, dtype=np.float32)`` — every lane's
observation, FFNN forward, arm step and all three objectives in one numpy op per stage;
it counts the arm-steps it actually simulated (``Evaluation.steps``; lanes that reached
the goal stop being simulated). naive: ``gymnasium.make("AssistiveArmReach-v0")`` and the
torch ``FFNN`` module, ``env.step(net.act(obs))`` one step at a time, over the same
controllers and tasks, for a few seconds. Both are measured in this run, on this machine.

The last line is machine-readable:
``batched_steps_per_s=<float> naive_steps_per_s=<float> ratio=<float>``.
Figures are printed, never asserted; other work on the same cores makes them noisy, so
the batched figure is the best of ``--repeats`` runs.
"""

from __future__ import annotations

import resource
import time
import tracemalloc
import warnings
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import tyro

import assistive_arm_gym  # noqa: F401  (registers the env id)
from assistive_arm_gym import FFNN, FFNNArch, evaluate_population, paper_task, sample_tasks


@dataclass(frozen=True)
class RolloutBench:
    """Throughput of the population evaluator against the loop a user would write."""

    P: int = 1400
    """Controllers (population size)."""
    K: int = 8
    """Tasks: paper P1 plus K-1 sampled."""
    steps: int = 200
    """Steps per episode (truncation)."""
    hidden: int = 8
    """Hidden units of the FFNN."""
    repeats: int = 3
    """Timed batched runs; the best is reported."""
    naive_seconds: float = 3.0
    """How long to run the naive loop, s."""
    seed: int = 0
    """Seed of the random weights and sampled tasks."""

    def __post_init__(self) -> None:
        if min(self.P, self.K, self.steps, self.repeats, self.hidden) < 1 or not self.naive_seconds > 0:
            raise ValueError("P, K, steps, hidden and repeats must be >= 1 and naive-seconds > 0")


def timed_batched(weights, tasks, arch, steps, dtype, repeats):
    """Best-of-``repeats`` throughput of evaluate_population; returns (steps/s, Evaluation)."""
    evaluate_population(weights[:8], tasks, arch, max_steps=min(steps, 5), dtype=dtype)  # warm-up
    best, ev = 0.0, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        ev = evaluate_population(weights, tasks, arch, max_steps=steps, dtype=dtype)
        best = max(best, ev.steps / (time.perf_counter() - t0))
    return best, ev


def timed_naive(weights, tasks, arch, steps, seconds):
    """The straightforward loop: one gymnasium env, one torch module, one step at a time."""
    env = gym.make("AssistiveArmReach-v0", obs_mode=arch.obs_mode, max_episode_steps=steps)
    nets = [FFNN.from_flat(w, arch) for w in weights[: min(len(weights), 64)]]
    n_steps, episode = 0, 0
    t0 = time.perf_counter()
    while True:
        net, task = nets[episode % len(nets)], tasks[episode % len(tasks)]
        obs, _ = env.reset(options={"task": task})
        while True:
            obs, _reward, terminated, truncated, _info = env.step(net.act(obs))
            n_steps += 1
            if terminated or truncated:
                break
        episode += 1
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds:
            env.close()
            return n_steps / elapsed, n_steps, episode


def main(argv: list[str] | None = None) -> None:
    args = tyro.cli(RolloutBench, args=argv, description=__doc__)
    warnings.filterwarnings("ignore", message=r".*reward returned by .step\(\). must be a float")
    arch = FFNNArch("paper", args.hidden)
    rng = np.random.default_rng(args.seed)
    weights = rng.normal(0.0, 1.0, size=(args.P, arch.n_params))
    tasks = [paper_task("P1")] + sample_tasks(rng, args.K - 1)
    lanes = args.P * args.K
    print(f"P={args.P} K={args.K} steps={args.steps} lanes={lanes} arch={arch} n_params={arch.n_params}")

    rate32, ev32 = timed_batched(weights, tasks, arch, args.steps, np.float32, args.repeats)
    episode_steps = int(ev32.per_task[..., 0].sum())
    print(
        f"batched float32: {rate32:.4g} arm-steps/s  ({ev32.steps} simulated, {episode_steps} in episodes, "
        f"success rate {ev32.success.mean():.4f}, best of {args.repeats})"
    )
    rate64, ev64 = timed_batched(weights, tasks, arch, args.steps, np.float64, args.repeats)
    print(f"batched float64: {rate64:.4g} arm-steps/s  ({ev64.steps} simulated)")

    # Peak of one float32 evaluation alone (tracemalloc sees numpy's buffers), untimed.
    tracemalloc.start()
    evaluate_population(weights, tasks, arch, max_steps=args.steps, dtype=np.float32)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()

    naive, n_naive, episodes = timed_naive(weights, tasks, arch, args.steps, args.naive_seconds)
    print(f"naive gymnasium.make + FFNN.act: {naive:.4g} steps/s  ({n_naive} steps, {episodes} episodes)")

    maxrss_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
    print(
        f"peak memory: maxrss {maxrss_mib:.0f} MiB (whole process, torch included); "
        f"evaluate_population float32 peak allocation {peak / 2**20:.1f} MiB (tracemalloc)"
    )
    print(f"batched_steps_per_s={rate32:.6g} naive_steps_per_s={naive:.6g} ratio={rate32 / naive:.6g}")


if __name__ == "__main__":
    main()
