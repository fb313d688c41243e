"""The RL baseline as a run: the training jobs (in spawned processes), their evaluation and the run directory.

Run directory: config.json (``"kind": "rl"``), tasks.json, front.csv (one row per policy),
history.csv (one row per PPO rollout or CAPQL chunk), models/<id>.zip (SB3) or
models/<id>.safetensors (CAPQL), tensorboard/, figures/learning_curves.png, summary.md.
"""

from __future__ import annotations

import importlib.util
import math
import multiprocessing as mp
import os
import queue as queue_mod
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import __version__ as sb3_version
from tqdm.auto import tqdm

from assistive_arm_gym.evaluation.evaluator import evaluate_policies
from assistive_arm_gym.evaluation.indicators import wilson_interval
from assistive_arm_gym.evaluation.profiles import load_profiles, profile_weights
from assistive_arm_gym.evaluation.results import Evaluation
from assistive_arm_gym.loading.rl_models import load_rl_policy, require_morl
from assistive_arm_gym.report.rl import rl_summary, write_learning_curves
from assistive_arm_gym.rl.capql import train_capql, write_capql_model
from assistive_arm_gym.rl.config import ALGOS, BaselineConfig, weight_set
from assistive_arm_gym.rl.ppo import train_ppo, write_model
from assistive_arm_gym.rundir.columns import PPO_FRONT_COLUMNS, PPO_HISTORY_COLUMNS, RUN_OUTPUTS
from assistive_arm_gym.rundir.contents import read_config, read_tasks, write_tasks
from assistive_arm_gym.rundir.files import write_csv, write_json, write_text
from assistive_arm_gym.sim.arm import ArmSpec
from assistive_arm_gym.sim.objectives import OBJECTIVE_NAMES, ObjectiveConfig
from assistive_arm_gym.sim.scene import Scene
from assistive_arm_gym.sim.tasks import Task, make_run_tasks
from assistive_arm_gym.util.machine import machine_info
from assistive_arm_gym.util.output_file import check_output_dir

__all__ = ["run_baseline"]


def _tasks(cfg: BaselineConfig, spec: ArmSpec, scene: Scene | None) -> tuple[list[Task], list[Task]]:
    if cfg.match:
        return read_tasks(cfg.match)
    return make_run_tasks(cfg.seed, cfg.train_tasks, cfg.heldout_tasks, cfg.heldout_seed, spec, scene=scene)


def _scene(cfg: BaselineConfig) -> Scene | None:
    """The boxes: --scene FILE, else the --match run's, else none; a --match run of another scene than --scene is refused."""
    given = Scene.from_file(cfg.scene) if cfg.scene else None
    if not cfg.match:
        return given
    recorded = read_config(cfg.match).get("scene")
    try:
        matched = Scene.from_dict(recorded) if recorded is not None else None
    except ValueError as exc:
        raise ValueError(f"--match {cfg.match}: config.json has no usable 'scene' ({exc})") from None
    if given is not None and given != matched:
        where = f"scene {matched.name!r}" if matched is not None else "free space"
        raise ValueError(f"--match {cfg.match} was trained in {where}, --scene gives {given.name!r}")
    return matched


def _spec(cfg: BaselineConfig) -> ArmSpec:
    """The arm: --arm FILE, else the --match run's, else the paper's; a --match run of another arm than --arm is refused."""
    given = ArmSpec.from_file(cfg.arm) if cfg.arm else None
    if cfg.match:
        try:
            matched = ArmSpec.from_dict(read_config(cfg.match)["spec"])
        except (KeyError, TypeError) as exc:
            raise ValueError(f"--match {cfg.match}: config.json has no usable 'spec' ({exc})") from None
        if given is not None and given != matched:
            raise ValueError(f"--match {cfg.match} was trained for arm {matched.name!r}, --arm gives {given.name!r}")
        return matched
    return given or ArmSpec()


def _budget_s(cfg: BaselineConfig) -> float | None:
    if cfg.match:
        if not (Path(cfg.match) / "config.json").is_file():
            raise ValueError(f"--match {cfg.match}: no config.json (is it a finished MOEA run?)")
        wall = read_config(cfg.match).get("wall_clock_s")
        if not wall:
            raise ValueError(f"--match {cfg.match}: config.json records no wall_clock_s")
        return float(wall)
    return cfg.budget_minutes * 60.0 or None


@dataclass(frozen=True)
class _Job:
    """One training run (a PPO, or the CAPQL of one seed), as handed to a worker process."""

    rid: str
    profile: str
    seed: int
    weights: tuple[float, ...]
    cfg: BaselineConfig
    budget_s: float | None
    model_path: str
    """PPO: the SB3 zip to write (CAPQL writes its read-outs, below)."""
    tb_dir: str | None
    curve_tasks: tuple[Task, ...]
    readout: tuple[tuple[str, tuple[float, ...], str], ...] = ()
    """CAPQL: the preferences to write a policy for: (name, weights, model file)."""
    spec: ArmSpec = field(default_factory=ArmSpec)
    """The arm trained for."""
    scene: Scene | None = None
    """The boxes it must not touch."""


def _train_job(job: _Job, queue=None) -> dict:
    """Train one run and write its model(s); returns its summary and history."""
    cfg = job.cfg
    torch.set_num_threads(cfg.torch_threads)
    if cfg.algo == "capql":
        return _train_capql_job(job, queue)
    ppo_kwargs = {
        "batch_size": cfg.batch_size,
        "n_epochs": cfg.n_epochs,
        "learning_rate": cfg.learning_rate,
        "gamma": cfg.gamma,
        "gae_lambda": cfg.gae_lambda,
        "ent_coef": cfg.ent_coef,
        "clip_range": cfg.clip_range,
        "policy_kwargs": {"log_std_init": cfg.log_std_init, "net_arch": dict(pi=list(cfg.net_arch), vf=list(cfg.net_arch))},
    }
    res = train_ppo(
        np.asarray(job.weights),
        cfg.timesteps,
        job.budget_s,
        cfg.n_envs,
        cfg.n_steps,
        cfg.vec,
        job.seed,
        ppo_kwargs,
        {
            "obs_mode": cfg.obs_mode,
            "stability": cfg.stability,
            "action_mode": cfg.action_mode,
            "spec": job.spec,
            "scene": job.scene,
        },
        job.tb_dir,
        job.rid,
        progress=None if queue is None else queue.put,
        reach=cfg.reach_cost,
        normalize=cfg.normalize,
        curve_tasks=job.curve_tasks,
        curve_every=cfg.curve_every,
    )
    write_model(res, job.model_path, {"profile": job.profile, "seed": job.seed, "weights": list(job.weights)})
    return {"env_steps": res.env_steps, "wall_clock_s": res.wall_clock_s, "stopped_by": res.stopped_by, "history": res.history}


def _train_capql_job(job: _Job, queue=None) -> dict:
    cfg = job.cfg
    res = train_capql(
        job.seed,
        cfg.timesteps,
        job.budget_s,
        cfg.obs_mode,
        cfg.stability,
        cfg.reach_cost,
        cfg.capql,
        cfg.learning_rate,
        cfg.gamma,
        cfg.batch_size,
        cfg.net_arch,
        curve_tasks=job.curve_tasks,
        curve_weights=job.weights,
        curve_every=cfg.curve_every,
        progress=None if queue is None else queue.put,
        action_mode=cfg.action_mode,
        spec=job.spec,
        scene=job.scene,
    )
    for name, w, path in job.readout:
        write_capql_model(res, path, w, {"profile": name, "seed": job.seed})
    return {"env_steps": res.env_steps, "wall_clock_s": res.wall_clock_s, "stopped_by": res.stopped_by, "history": res.history}


def _run_jobs(jobs: list[_Job], n_procs: int, bar) -> list[dict]:
    """Every job, ``n_procs`` at a time in spawned processes (in this one when 1), progress on ``bar``."""
    if n_procs <= 1:
        results = []
        for job in jobs:
            bar.set_postfix(run=job.rid)
            r = _train_job(job, _BarQueue(bar))
            bar.total -= job.cfg.timesteps - r["env_steps"]  # a run cut by the budget leaves steps undone
            results.append(r)
        return results
    ctx = mp.get_context("spawn")  # torch and fork do not mix; workers import the package afresh
    with ctx.Manager() as manager, ProcessPoolExecutor(n_procs, mp_context=ctx) as pool:
        q = manager.Queue()
        futures = [pool.submit(_train_job, job, q) for job in jobs]
        pending = set(futures)
        while pending:
            try:
                bar.update(q.get(timeout=0.5))
            except queue_mod.Empty:
                pass
            for f in [f for f in pending if f.done()]:
                pending.discard(f)
                bar.total -= jobs[futures.index(f)].cfg.timesteps - f.result()["env_steps"]
                bar.refresh()
        while not q.empty():
            bar.update(q.get())
        return [f.result() for f in futures]


class _BarQueue:
    def __init__(self, bar):
        self.bar = bar

    def put(self, n: int) -> None:
        self.bar.update(n)


def run_baseline(cfg: BaselineConfig) -> Path:
    """Train the RL policies (PPO per profile and seed, or CAPQL per seed read out at every profile),
    evaluate them and write the run directory."""
    if cfg.algo == "capql":
        require_morl()  # before anything is written
    weights = _weights(cfg)
    budget_s = _budget_s(cfg)
    out = Path(cfg.out)
    inputs = {"arm file": cfg.arm, "profiles file": cfg.profiles_file, "hyperparameter file": cfg.hyperparams}
    check_output_dir(out, "--out", inputs, ("config.json", "models", *RUN_OUTPUTS))
    if (out / "front.csv").exists() and not cfg.overwrite:
        raise ValueError(f"{out} already holds a finished run; pass --overwrite or choose another --out")
    spec, scene, objective = _spec(cfg), _scene(cfg), ObjectiveConfig(stability=cfg.stability)
    train_tasks, heldout_tasks = _tasks(cfg, spec, scene)
    tb_dir = _start_run_dir(cfg, out, train_tasks, heldout_tasks)

    seeds = [cfg.seed + i for i in range(cfg.n_seeds)]
    runs = [(p, seed) for p in weights for seed in seeds] if cfg.algo == "ppo" else [("capql", seed) for seed in seeds]
    n_procs = min(cfg.jobs or os.cpu_count() or 1, len(runs))
    # The runs go in rounds of n_procs at once; each round gets an equal share of the wall clock,
    # so the whole side fits the budget (3 runs on 2 processes: 2 rounds of budget / 2).
    per_run_s = budget_s / math.ceil(len(runs) / n_procs) if budget_s else None
    curve = tuple(heldout_tasks[: cfg.curve_tasks])
    jobs, members = _jobs(cfg, weights, runs, seeds, per_run_s, curve, out / "models", tb_dir, spec, scene)
    trained, wall = _train_all(cfg, jobs, len(runs), n_procs)

    policies = [load_rl_policy(path, spec=spec, name=rid) for rid, *_, path in members]
    ev_train = evaluate_policies(policies, train_tasks, spec, objective, scene=scene)
    ev_held = evaluate_policies(policies, heldout_tasks, spec, objective, scene=scene)
    history = [{"id": j.rid, "profile": j.profile, "seed": j.seed, **row} for j, r in zip(jobs, trained) for row in r["history"]]
    rows = _front_rows(cfg, members, trained, ev_train, ev_held, len(heldout_tasks))
    write_csv(out / "history.csv", PPO_HISTORY_COLUMNS, history)
    config = _run_config(cfg, spec, scene, objective, weights, budget_s, n_procs, wall, jobs, trained, tb_dir)
    write_json(out / "config.json", config)
    write_csv(out / "front.csv", PPO_FRONT_COLUMNS, rows)
    figure = None
    try:
        figure = write_learning_curves(out, history, ALGOS[cfg.algo])
    except Exception as exc:  # a figure must not cost the run
        print(f"warning: learning curves not drawn ({exc})", file=sys.stderr)
    write_text(
        out / "summary.md", rl_summary(out, cfg, config, rows, ev_train, ev_held, len(train_tasks), len(heldout_tasks), figure)
    )
    print(f"run written to {out}/ ({len(rows)} {ALGOS[cfg.algo]} policies, {config['env_steps']:,} env steps, {wall:.1f} s)")
    return out


def _weights(cfg: BaselineConfig) -> dict[str, np.ndarray]:
    """The preference weights to train for, by profile name: --profiles (from --profiles-file or the built-in
    ones), then --weight-set's."""
    profiles = load_profiles(cfg.profiles_file or None)  # the built-in ones without a file
    weights = {p: profile_weights(p, profiles) for p in cfg.profiles}
    weights.update(weight_set(cfg.weight_set) if cfg.weight_set else {})
    return weights


def _start_run_dir(cfg: BaselineConfig, out: Path, train_tasks: list[Task], heldout_tasks: list[Task]) -> Path | None:
    """Make the run directory (a finished run's front.csv removed) with models/ and tasks.json; returns
    the TensorBoard folder, or ``None`` without --tensorboard or TensorBoard."""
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
    return tb_dir


_Member = tuple[str, str, int, tuple[float, ...], int, Path]
"""A policy of the run: (id, profile, seed, weights, the index of the job that trained it, its model file)."""


def _jobs(
    cfg: BaselineConfig,
    weights: dict[str, np.ndarray],
    runs: list[tuple[str, int]],
    seeds: list[int],
    per_run_s: float | None,
    curve: tuple[Task, ...],
    models: Path,
    tb_dir: Path | None,
    spec: ArmSpec,
    scene: Scene | None,
) -> tuple[list[_Job], list[_Member]]:
    """The training jobs (a PPO per profile and seed, or a CAPQL per seed) and the policies they make."""
    w_of = {p: tuple(map(float, w)) for p, w in weights.items()}
    tb = None if tb_dir is None else str(tb_dir)
    if cfg.algo == "ppo":
        jobs = [
            _Job(
                f"{p}_s{seed}",
                p,
                seed,
                w_of[p],
                cfg,
                per_run_s,
                str(models / f"{p}_s{seed}.zip"),
                tb,
                curve,
                spec=spec,
                scene=scene,
            )
            for p, seed in runs
        ]
        members = [(j.rid, j.profile, j.seed, j.weights, i, Path(j.model_path)) for i, j in enumerate(jobs)]
        return jobs, members
    # one CAPQL per seed; its learning curve is read out at the balanced preference (or the first one asked for)
    on = "balanced" if "balanced" in w_of else next(iter(w_of))
    readout = {s: tuple((p, w, str(models / f"{p}_s{s}.safetensors")) for p, w in w_of.items()) for s in seeds}
    jobs = [_Job(f"capql_s{s}", on, s, w_of[on], cfg, per_run_s, "", None, curve, readout[s], spec, scene) for s in seeds]
    members = [(f"{p}_s{j.seed}", p, j.seed, w, i, Path(path)) for i, j in enumerate(jobs) for p, w, path in j.readout]
    return jobs, members


def _train_all(cfg: BaselineConfig, jobs: list[_Job], n_runs: int, n_procs: int) -> tuple[list[dict], float]:
    """Run every job under a progress bar; returns their results and the wall clock it took (s)."""
    bar = tqdm(
        total=n_runs * cfg.timesteps,
        unit="step",
        unit_scale=True,
        disable=not cfg.progress,
        dynamic_ncols=True,
        file=sys.stderr,
    )
    started = time.perf_counter()
    trained = _run_jobs(jobs, n_procs, bar)
    bar.close()
    return trained, time.perf_counter() - started


def _front_rows(
    cfg: BaselineConfig, members: list[_Member], trained: list[dict], ev_train: Evaluation, ev_held: Evaluation, n_heldout: int
) -> list[dict]:
    """front.csv's rows: each policy's objectives and success on both task sets, its profile and its training."""
    lo, hi = wilson_interval(ev_held.success.sum(axis=1), n_heldout)
    rows = []
    for i, (rid, profile, seed, w, k, _) in enumerate(members):
        r = trained[k]
        rows.append(
            {
                "id": rid,
                **{k: repr(float(v)) for k, v in zip(OBJECTIVE_NAMES, ev_train.objectives[i])},
                "train_success": f"{ev_train.success_rate[i]:.6g}",
                "heldout_success": f"{ev_held.success_rate[i]:.6g}",
                "profile": profile,
                "seed": seed,
                "w_time": repr(float(w[0])),
                "w_distance": repr(float(w[1])),
                "w_stability": repr(float(w[2])),
                "obs_mode": cfg.obs_mode,
                "action_mode": cfg.action_mode,
                "env_steps": r["env_steps"],
                "wall_clock_s": f"{r['wall_clock_s']:.3f}",
                "stopped_by": r["stopped_by"],
                **{f"heldout_{k}": repr(float(v)) for k, v in zip(OBJECTIVE_NAMES, ev_held.objectives[i])},
                "heldout_success_low": f"{lo[i]:.6g}",
                "heldout_success_high": f"{hi[i]:.6g}",
            }
        )
    return rows


def _run_config(
    cfg: BaselineConfig,
    spec: ArmSpec,
    scene: Scene | None,
    objective: ObjectiveConfig,
    weights: dict[str, np.ndarray],
    budget_s: float | None,
    n_procs: int,
    wall: float,
    jobs: list[_Job],
    trained: list[dict],
    tb_dir: Path | None,
) -> dict[str, Any]:
    """config.json of the run: its settings, arm, scene, objective, budget, what each job spent, versions, machine."""
    env_steps = sum(r["env_steps"] for r in trained)
    return {
        "kind": "rl",
        "algo": cfg.algo,
        "algo_name": ALGOS[cfg.algo],
        "config": asdict(cfg),
        "arch": {
            "obs_mode": cfg.obs_mode,
            "action_mode": cfg.action_mode,
            **(
                {"policy": "MlpPolicy", "net_arch": list(cfg.net_arch), "activation": "tanh"}
                if cfg.algo == "ppo"
                else {"policy": "CAPQL Policy(obs, w)", "net_arch": list(cfg.net_arch), "activation": "relu"}
            ),
        },
        "reach": cfg.reach_cost.to_dict() if cfg.reach_cost else None,
        "spec": spec.to_dict(),
        "scene": scene.to_dict() if scene is not None else None,
        "objective": objective.to_dict(),
        "profiles": {p: w.tolist() for p, w in weights.items()},
        "budget_s": budget_s,
        "jobs": n_procs,
        "wall_clock_s": round(wall, 3),
        "train_wall_clock_s": round(sum(r["wall_clock_s"] for r in trained), 3),
        "env_steps": int(env_steps),
        "runs": [
            {"id": j.rid, "env_steps": r["env_steps"], "wall_clock_s": round(r["wall_clock_s"], 3), "stopped_by": r["stopped_by"]}
            for j, r in zip(jobs, trained)
        ],
        "tensorboard": str(tb_dir) if tb_dir else None,
        "status": "finished",
        "versions": {"stable_baselines3": sb3_version, "torch": torch.__version__, **_morl_version(cfg)},
        "machine": machine_info(),
    }


def _morl_version(cfg: BaselineConfig) -> dict:
    if cfg.algo != "capql":
        return {}
    return {"morl_baselines": version("morl-baselines")}
