"""The PPO baseline as a run: one SB3 PPO per task profile and seed, evaluated like the MOEA's front.

    python training/rl_baseline.py                            # 4 profiles x 1 seed, 10 min in all
    python training/rl_baseline.py --match runs/paper         # the MOEA run's tasks and wall clock
    python training/rl_baseline.py --quick --out runs/ppo_q   # a few thousand steps, for tests

Each run trains on the env scalarised with its profile's weights (tasks drawn from the
workspace at every reset), on the batched core (``--vec batched``) or on SB3's
``DummyVecEnv`` of ``gymnasium.make`` envs (``--vec dummy``). Every trained policy is then
evaluated deterministically on the training and held-out tasks.

Run directory: config.json, tasks.json, front.csv (one row per PPO policy), history.csv
(one row per PPO rollout), models/<id>.zip (SB3), tensorboard/, summary.md.
"""

from __future__ import annotations

import importlib.util
import platform
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import tyro

from .. import core
from ..arm import ArmSpec
from ..evaluator import evaluate_policies
from ..profiles import load_profiles, profile_weights
from ..runs import PPO_FRONT_COLUMNS, PPO_HISTORY_COLUMNS, read_config, read_tasks, write_csv, write_json, write_tasks, write_text
from ..tasks import Task, make_run_tasks
from .ppo import VEC_KINDS, sb3_policy, train_ppo

__all__ = ["BaselineConfig", "run_baseline", "main"]


@dataclass(frozen=True)
class BaselineConfig:
    """PPO on the scalarised reach env, per task profile (SB3 defaults unless noted)."""

    out: str = "runs/ppo"
    """Run directory to write (an existing finished run is refused unless --overwrite)."""
    seed: int = 0
    """First seed; the runs of a profile use seed, seed+1, ... It also draws the tasks, as the MOEA's seed does."""
    n_seeds: int = 1
    """PPO runs (seeds) per profile."""
    profiles: tuple[str, ...] = ("glass_of_water", "empty_bottle", "shortest_path", "balanced")
    """Task profiles to train one PPO policy each for (their weights come from assistive_arm_gym.profiles)."""
    profiles_file: str | None = None
    """JSON file with extra profiles, as assistive_arm_gym.profiles.load_profiles reads it:
    {"name": {"method": "asf", "weights": [w_time, w_distance, w_stability]}}; PPO uses only the weights."""
    obs_mode: str = "paper"
    """Policy input: 'paper' (goal - hand, the paper's 3 inputs) or 'joints' (12 values, the richer option)."""
    budget_minutes: float = 10.0
    """Wall clock for the whole PPO side (all profiles x seeds together, split evenly per run), so it compares
    with one MOEA run; 0: no limit."""
    timesteps: int = 5_000_000
    """Most env steps per run (a run stops at this or at its share of the budget, whichever comes first)."""
    match: str | None = None
    """A MOEA run directory: use its tasks.json and its wall_clock_s as the budget (overrides --budget-minutes)."""
    vec: str = "batched"
    """Sampling: 'batched' (one SB3 VecEnv over the batched core) or 'dummy' (SB3 DummyVecEnv of gymnasium.make envs)."""
    n_envs: int = 16
    """Lanes (parallel envs) PPO samples from."""
    n_steps: int = 128
    """PPO steps per lane per rollout; n_envs x n_steps = 2048 is SB3's default rollout size."""
    batch_size: int = 64
    """PPO minibatch size (SB3 default)."""
    n_epochs: int = 10
    """PPO epochs per rollout (SB3 default)."""
    learning_rate: float = 3e-4
    """Adam learning rate (SB3 default)."""
    train_tasks: int = 16
    """Training tasks the policies are evaluated on: P1 plus sampled ones, drawn as the MOEA draws them (ignored with --match)."""
    heldout_tasks: int = 200
    """Held-out tasks (ignored with --match)."""
    heldout_seed: int = 1_000_003
    """Seed of the held-out tasks (the MOEA's default)."""
    tensorboard: bool = True
    """Write TensorBoard logs to <out>/tensorboard (needs the tensorboard package)."""
    torch_threads: int = 1
    """Torch CPU threads (small MLPs run fastest on one)."""
    quick: bool = False
    """Tiny run for tests: 512 steps per profile, 8 lanes x 32 steps, 2 epochs, 3 training and 20 held-out tasks."""
    progress: bool = True
    """Show a progress bar."""
    overwrite: bool = False
    """Allow writing into a directory that already holds a finished run."""

    def __post_init__(self) -> None:
        core.obs_dim(self.obs_mode)
        if self.vec not in VEC_KINDS:
            raise ValueError(f"--vec must be one of {VEC_KINDS}, got {self.vec!r}")
        if self.budget_minutes < 0:
            raise ValueError(f"--budget-minutes must be >= 0, got {self.budget_minutes}")
        for name in (
            "n_seeds",
            "timesteps",
            "n_envs",
            "n_steps",
            "batch_size",
            "n_epochs",
            "train_tasks",
            "heldout_tasks",
            "torch_threads",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(self, name)}")
        if not self.profiles:
            raise ValueError("--profiles needs at least one profile")

    def effective(self) -> BaselineConfig:
        """The config with --quick applied."""
        if not self.quick:
            return self
        return replace(
            self,
            timesteps=512,
            n_envs=8,
            n_steps=32,
            n_epochs=2,
            train_tasks=3,
            heldout_tasks=20,
            budget_minutes=min(self.budget_minutes, 2.0) or 2.0,
        )


def _tasks(cfg: BaselineConfig, spec: ArmSpec) -> tuple[list[Task], list[Task]]:
    if cfg.match:
        return read_tasks(cfg.match)
    return make_run_tasks(cfg.seed, cfg.train_tasks, cfg.heldout_tasks, cfg.heldout_seed, spec)


def _budget_s(cfg: BaselineConfig) -> float | None:
    if cfg.match:
        if not (Path(cfg.match) / "config.json").is_file():
            raise ValueError(f"--match {cfg.match}: no config.json (is it a finished MOEA run?)")
        wall = read_config(cfg.match).get("wall_clock_s")
        if not wall:
            raise ValueError(f"--match {cfg.match}: config.json records no wall_clock_s")
        return float(wall)
    return cfg.budget_minutes * 60.0 or None


def run_baseline(cfg: BaselineConfig) -> Path:
    """Train one PPO policy per profile and seed, evaluate them and write the run directory."""
    profiles = load_profiles(cfg.profiles_file or None)  # the built-in ones without a file
    weights = {p: profile_weights(p, profiles) for p in cfg.profiles}
    budget_s = _budget_s(cfg)
    out = Path(cfg.out)
    if (out / "front.csv").exists() and not cfg.overwrite:
        raise ValueError(f"{out} already holds a finished run; pass --overwrite or choose another --out")
    spec, objective = ArmSpec(), core.ObjectiveConfig()
    train_tasks, heldout_tasks = _tasks(cfg, spec)

    import torch
    from stable_baselines3 import __version__ as sb3_version
    from tqdm.auto import tqdm

    torch.set_num_threads(cfg.torch_threads)
    out.mkdir(parents=True, exist_ok=True)
    (out / "front.csv").unlink(missing_ok=True)
    (out / "models").mkdir(exist_ok=True)
    tb_dir = None
    if cfg.tensorboard:
        if importlib.util.find_spec("tensorboard") is None:
            print("warning: tensorboard is not installed, so no TensorBoard logs (pip install tensorboard)", file=sys.stderr)
        else:
            tb_dir = out / "tensorboard"
    write_tasks(out, train_tasks, heldout_tasks)

    runs = [(p, cfg.seed + i) for p in cfg.profiles for i in range(cfg.n_seeds)]
    per_run_s = budget_s / len(runs) if budget_s else None
    env_kwargs = {"obs_mode": cfg.obs_mode}  # the env's objective defaults are ObjectiveConfig()'s
    ppo_kwargs = {"batch_size": cfg.batch_size, "n_epochs": cfg.n_epochs, "learning_rate": cfg.learning_rate}
    bar = tqdm(
        total=len(runs) * cfg.timesteps,
        unit="step",
        unit_scale=True,
        disable=not cfg.progress,
        dynamic_ncols=True,
        file=sys.stderr,
    )
    results, history = [], []
    started = time.perf_counter()
    for profile, seed in runs:
        rid = f"{profile}_s{seed}"
        bar.set_postfix(run=rid)
        res = train_ppo(
            weights[profile],
            cfg.timesteps,
            per_run_s,
            cfg.n_envs,
            cfg.n_steps,
            cfg.vec,
            seed,
            ppo_kwargs,
            env_kwargs,
            tb_dir,
            rid,
            progress=bar.update,
        )
        bar.total -= cfg.timesteps - res.env_steps  # a run cut by the budget leaves steps undone
        bar.refresh()
        res.model.save(out / "models" / f"{rid}.zip")
        history += [{"id": rid, "profile": profile, "seed": seed, **row} for row in res.history]
        results.append((rid, profile, seed, res))
    bar.close()
    wall = time.perf_counter() - started

    policies = [sb3_policy(res.model.policy, rid, cfg.obs_mode) for rid, _, _, res in results]
    ev_train = evaluate_policies(policies, train_tasks, spec, objective)
    ev_held = evaluate_policies(policies, heldout_tasks, spec, objective)
    rows = []
    for i, (rid, profile, seed, res) in enumerate(results):
        w = weights[profile]
        rows.append(
            {
                "id": rid,
                **{k: repr(float(v)) for k, v in zip(core.OBJECTIVE_NAMES, ev_train.objectives[i])},
                "train_success": f"{ev_train.success_rate[i]:.6g}",
                "heldout_success": f"{ev_held.success_rate[i]:.6g}",
                "profile": profile,
                "seed": seed,
                "w_time": repr(float(w[0])),
                "w_distance": repr(float(w[1])),
                "w_stability": repr(float(w[2])),
                "obs_mode": cfg.obs_mode,
                "env_steps": res.env_steps,
                "wall_clock_s": f"{res.wall_clock_s:.3f}",
                "stopped_by": res.stopped_by,
            }
        )
    write_csv(out / "history.csv", PPO_HISTORY_COLUMNS, history)
    env_steps = sum(r.env_steps for *_, r in results)
    config: dict[str, Any] = {
        "kind": "ppo",
        "config": asdict(cfg),
        "arch": {"obs_mode": cfg.obs_mode, "policy": "MlpPolicy", "net_arch": "SB3 default (pi=[64, 64], vf=[64, 64], tanh)"},
        "spec": spec.to_dict(),
        "objective": objective.to_dict(),
        "profiles": {p: w.tolist() for p, w in weights.items()},
        "budget_s": budget_s,
        "wall_clock_s": round(sum(r.wall_clock_s for *_, r in results), 3),
        "env_steps": int(env_steps),
        "runs": [
            {"id": rid, "env_steps": r.env_steps, "wall_clock_s": round(r.wall_clock_s, 3), "stopped_by": r.stopped_by}
            for rid, _, _, r in results
        ],
        "tensorboard": str(tb_dir) if tb_dir else None,
        "status": "finished",
        "versions": {"stable_baselines3": sb3_version, "torch": torch.__version__},
        "machine": {"python": platform.python_version(), "platform": platform.platform()},
    }
    write_json(out / "config.json", config)
    write_csv(out / "front.csv", PPO_FRONT_COLUMNS, rows)
    lines = [
        f"# PPO baseline `{out.name}`",
        "",
        f'SB3 {sb3_version} `PPO("MlpPolicy", env)`, obs mode `{cfg.obs_mode}`, {cfg.n_envs} lanes ({cfg.vec}), '
        f"{len(runs)} runs in {wall:.1f} s ({config['env_steps']:,} env steps, "
        f"{config['env_steps'] / max(wall, 1e-9):.0f} steps/s including training)"
        + (f"; budget {budget_s:.0f} s in all." if budget_s else "."),
        "",
        f"Evaluated deterministically on {len(train_tasks)} training and {len(heldout_tasks)} held-out tasks:",
        "",
        "| id | f_time | f_distance | f_stability | train success | held-out success | env steps | stopped by |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for i, r in enumerate(rows):
        o = ev_train.objectives[i]
        lines.append(
            f"| {r['id']} | {o[0]:.1f} | {o[1]:.4f} | {o[2]:.3f} | {ev_train.success_rate[i]:.0%} | "
            f"{ev_held.success_rate[i]:.1%} | {r['env_steps']:,} | {r['stopped_by']} |"
        )
    write_text(out / "summary.md", "\n".join(lines) + "\n")
    print(f"run written to {out}/ ({len(runs)} PPO policies, {config['env_steps']:,} env steps, {wall:.1f} s)")
    return out


def main(argv: list[str] | None = None) -> int:
    """``rl_baseline.py`` / ``assistive-arm ppo``: exit 0 written, 2 bad input."""
    try:
        cfg = tyro.cli(BaselineConfig, args=argv, prog="rl_baseline.py", description=__doc__).effective()
        run_baseline(cfg)
    except (ValueError, OSError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0
