"""Throughput of the population evaluator against the loop a user would write.

    python bench/rollout.py                 # P=1400 controllers x K=8 tasks x 200 steps
    python bench/rollout.py --P 200 --K 4 --naive-seconds 1
    python bench/rollout.py --scene examples/scenes/table.toml   # also: what the scene's clearance costs
    python bench/rollout.py --scene examples/scenes/table.toml --docs docs/results/performance.md

batched: ``evaluate_population(weights, tasks, dtype=np.float32)`` — every lane's
observation, FFNN forward, arm step and all three objectives in one numpy op per stage;
it counts the arm-steps it actually simulated (``Evaluation.steps``; lanes that reached
the goal stop being simulated). naive: ``gymnasium.make("AssistiveArmReach-v0")`` and the
torch ``FFNN`` module, ``env.step(net.act(obs))`` one step at a time, over the same
controllers and tasks, for a few seconds. Both are measured in this run, on this machine.
With ``--scene``: the core step of the same P x K lanes (float32, random actions, tasks drawn
collision-free in the scene) timed with and without the scene; the difference is what the
clearance of every lane at every step costs, printed as a share of the step without it.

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
from pathlib import Path
from typing import Annotated

import gymnasium as gym
import numpy as np
import tyro

import assistive_arm_gym
from assistive_arm_gym import FFNN, FFNNArch, evaluate_population, paper_task, sample_tasks
from assistive_arm_gym.sim import step as core
from assistive_arm_gym.sim.arm import ArmSpec
from assistive_arm_gym.sim.lanes import Lanes
from assistive_arm_gym.sim.objectives import ObjectiveConfig
from assistive_arm_gym.sim.scene import Scene
from assistive_arm_gym.util.cli_help import optional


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
    scene: Annotated[str | None, optional("FILE")] = None
    """Scene file: also time the core step with and without its clearance (the same lanes, the same actions)."""
    docs: Annotated[str | None, optional("PAGE")] = None
    """Also write the figures as this docs page (stamped with date, commit, machine and this command)."""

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


def timed_core(lanes0, spec, scene, actions, repeats) -> float:
    """Best-of-``repeats`` seconds of ``len(actions)`` core steps of copies of ``lanes0``."""
    cfg = ObjectiveConfig()
    best = float("inf")
    for _ in range(repeats):
        lanes = lanes0.take(np.arange(len(lanes0)))
        t0 = time.perf_counter()
        for act in actions:
            core.step_components(lanes, act, spec, cfg, "joint", scene)
        best = min(best, time.perf_counter() - t0)
    return best


def scene_cost(args: RolloutBench, rng: np.random.Generator) -> float:
    spec, scene = ArmSpec(), Scene.from_file(args.scene)
    tasks = sample_tasks(rng, args.K, spec, scene=scene)
    start = np.repeat(np.array([t.start_q for t in tasks]), args.P, axis=0)
    goal = np.repeat(np.array([t.goal for t in tasks]), args.P, axis=0)
    lanes = Lanes.start(spec, start, goal, dtype=np.float32, scene=scene)
    steps = min(args.steps, 50)
    actions = rng.uniform(-1.0, 1.0, size=(steps, 3, len(lanes))).astype(np.float32)
    free = timed_core(lanes, spec, None, actions, args.repeats)
    with_scene = timed_core(lanes, spec, scene, actions, args.repeats)
    share = (with_scene - free) / free
    print(
        f"core step, {len(lanes)} lanes x {steps} steps float32: {free / steps * 1e3:.3f} ms a step without a scene, "
        f"{with_scene / steps * 1e3:.3f} ms in {scene.name!r} ({len(scene.shapes)} shapes): the clearance costs "
        f"{share * 100:.0f} % of the step"
    )
    return share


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
    share = scene_cost(args, rng) if args.scene is not None else None
    if share is not None:
        print(f"scene_clearance_share={share:.4g}")
    if args.docs:
        rows = [
            ("population evaluator, float32 (the search), one process", f"{rate32 / 1e6:.2f} M arm-steps/s"),
            ("population evaluator, float64 (reports)", f"{rate64 / 1e6:.2f} M arm-steps/s"),
            ("naive loop: `gymnasium.make` + `FFNN.act`, one step at a time", f"{naive:,.0f} steps/s"),
            ("batched float32 / naive", f"{rate32 / naive:,.0f}"),
            ("peak memory, whole process (torch included)", f"{maxrss_mib:.0f} MiB"),
            ("peak allocation of one float32 evaluation", f"{peak / 2**20:.1f} MiB"),
        ]
        if share is not None:
            what = f"the clearance in scene `{Path(args.scene).stem}`, as a share of the core step without it"
            rows.append((what, f"{share * 100:.0f} %"))
        write_page(Path(args.docs), args, rows, argv)
    print(f"batched_steps_per_s={rate32:.6g} naive_steps_per_s={naive:.6g} ratio={rate32 / naive:.6g}")


def write_page(page: Path, args: RolloutBench, rows: list[tuple[str, str]], argv: list[str] | None) -> None:
    import datetime
    import sys

    from assistive_arm_gym.report.sweep import commit_of, machine_line
    from assistive_arm_gym.rundir.files import write_text
    from assistive_arm_gym.util.machine import machine_info

    given = list(sys.argv[1:] if argv is None else argv)
    lines = [
        "# The evaluator's throughput",
        "",
        f"{datetime.date.today().isoformat()}, commit `{commit_of(Path(assistive_arm_gym.__file__).parent)}`, seed {args.seed}; "
        f"{machine_line([machine_info()])}. P = {args.P} controllers x K = {args.K} tasks x {args.steps} steps, "
        f"every objective; the batched figures are the best of {args.repeats} runs. Regenerate: "
        f"`python bench/rollout.py {' '.join(given)}` (alone on the machine: other work makes it slower).",
        "",
        "| what | measured |",
        "|---|---|",
        *(f"| {what} | {value} |" for what, value in rows),
    ]
    write_text(page, "\n".join(lines) + "\n")
    print(f"{page} written")


if __name__ == "__main__":
    main()
