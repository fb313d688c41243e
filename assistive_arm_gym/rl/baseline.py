"""The RL baseline as a run: one SB3 PPO per task profile and seed (or one morl-baselines CAPQL
per seed, read out at every profile's weights), evaluated like the MOEA's front.

    python training/rl_baseline.py                            # 4 profiles x 3 seeds, 10 min in all
    python training/rl_baseline.py --match runs/paper         # the MOEA run's tasks and wall clock
    python training/rl_baseline.py --quick --out runs/ppo_q   # a few thousand steps, for tests
    python training/rl_baseline.py --algo capql --out runs/capql   # the MORL peer ([morl] extra)

Each run trains on the env scalarised with its profile's weights (tasks drawn from the
workspace at every reset), on the batched core (``--vec batched``) or on SB3's
``DummyVecEnv`` of ``gymnasium.make`` envs (``--vec dummy``). Every trained policy is then
evaluated deterministically on the training and held-out tasks.

Run directory: config.json, tasks.json, front.csv (one row per PPO policy), history.csv
(one row per PPO rollout), models/<id>.zip (SB3) or models/<id>.safetensors (CAPQL), tensorboard/, summary.md.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import tyro

from .. import core
from ..arm import ArmSpec
from ..evaluator import evaluate_policies
from ..indicators import wilson_interval
from ..profiles import load_profiles, profile_weights
from ..runs import (
    PPO_FRONT_COLUMNS,
    PPO_HISTORY_COLUMNS,
    machine_info,
    read_config,
    read_tasks,
    write_csv,
    write_json,
    write_tasks,
    write_text,
)
from ..tasks import Task, make_run_tasks
from ..wrappers import ReachCost
from .capql import CapqlSettings, require_morl
from .hyperparams import default_file, load_hyperparams
from .ppo import VEC_KINDS, load_rl_policy, train_ppo, write_model

__all__ = ["BaselineConfig", "parse_baseline_config", "run_baseline", "main"]


@dataclass(frozen=True)
class BaselineConfig:
    """PPO on the scalarised reach env with the reach constraint, per task profile and seed (or CAPQL per seed).

    The hyper-parameters' defaults come from the rl-zoo3-format YAML (``--hyperparams``, default
    ``assistive_arm_gym/rl/hyperparams/<algo>.yml``); flags given on the command line win."""

    out: str = "runs/ppo"
    """Run directory to write (an existing finished run is refused unless --overwrite)."""
    algo: str = "ppo"
    """'ppo' (SB3 PPO, one policy per profile and seed) or 'capql' (morl-baselines' CAPQL: one preference-conditioned
    policy per seed on the vector reward, read out at every profile's weights; needs pip install -e '.[morl]')."""
    seed: int = 0
    """First seed; the runs of a profile use seed, seed+1, ... It also draws the tasks, as the MOEA's seed does."""
    n_seeds: int = 3
    """PPO runs (seeds) per profile."""
    profiles: tuple[str, ...] = ("glass_of_water", "empty_bottle", "shortest_path", "balanced")
    """Task profiles to train one PPO policy each for (their weights come from assistive_arm_gym.profiles)."""
    profiles_file: str | None = None
    """JSON file with extra profiles, as assistive_arm_gym.profiles.load_profiles reads it:
    {"name": {"method": "asf", "weights": [w_time, w_distance, w_stability]}}; PPO uses only the weights."""
    weight_set: int = 0
    """Also train one PPO per weight vector of an even spread over the simplex with this many divisions per
    axis (the simple MORL set; 3 gives 10 vectors), named w<t>_<d>_<s>."""
    hyperparams: str | None = None
    """rl-zoo3-format YAML with an 'AssistiveArmReach-v0' section (default: the package's rl/hyperparams/<algo>.yml)."""
    stability: str = "paper"
    """The stability objective PPO is rewarded and judged by: 'paper' or 'smooth' (as training/moea_ffnn.py --stability)."""
    obs_mode: str = "paper"
    """Policy input: 'paper' (3), 'joints' (12), 'motion' (9: with hand velocity and previous action) or 'motion_joints' (15)."""
    budget_minutes: float = 10.0
    """Wall clock for the whole PPO side (all profiles x seeds together, in rounds of --jobs processes; each round gets
    an equal share), so it compares with one MOEA run; 0: no limit. Evaluation at the end comes on top."""
    timesteps: int = 5_000_000
    """Most env steps per run (a run stops at this or at its share of the budget, whichever comes first)."""
    match: str | None = None
    """A MOEA run directory: use its tasks.json and its wall_clock_s as the budget (overrides --budget-minutes)."""
    vec: str = "batched"
    """Sampling: 'batched' (one SB3 VecEnv over the batched core) or 'dummy' (SB3 DummyVecEnv of gymnasium.make envs)."""
    jobs: int = 0
    """Runs trained at once, one process each (0: one per core; 1: in this process)."""
    n_envs: int = 16
    """Lanes (parallel envs) PPO samples from."""
    n_steps: int = 128
    """PPO steps per lane per rollout."""
    batch_size: int = 64
    """PPO minibatch size."""
    n_epochs: int = 10
    """PPO epochs per rollout."""
    learning_rate: float = 3e-4
    """Adam learning rate."""
    gamma: float = 0.99
    """Discount."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    ent_coef: float = 0.0
    """Entropy bonus."""
    clip_range: float = 0.2
    """PPO clip range."""
    log_std_init: float = 0.0
    """Initial log standard deviation of the Gaussian policy (exploration noise; the stability objective punishes it)."""
    net_arch: tuple[int, ...] = (64, 64)
    """Hidden layers of the policy and of the value network."""
    normalize: bool = False
    """SB3 VecNormalize on observations and rewards (the observation statistics are saved with each model)."""
    constrained: bool = True
    """Pose the reach constraint (see --reach.*); --no-constrained is the bare scalarised reward, which rewards standing still."""
    reach: ReachCost = field(default_factory=ReachCost)
    """The reach constraint as reward terms (assistive_arm_gym.wrappers.ReachCost); its gamma is set to --gamma."""
    capql: CapqlSettings = field(default_factory=CapqlSettings)
    """CAPQL's own hyper-parameters (with --algo capql; it shares --learning-rate, --gamma, --batch-size, --net-arch)."""
    train_tasks: int = 16
    """Training tasks the policies are evaluated on: P1 plus sampled ones, drawn as the MOEA draws them (ignored with --match)."""
    heldout_tasks: int = 200
    """Held-out tasks (ignored with --match)."""
    heldout_seed: int = 1_000_003
    """Seed of the held-out tasks (the MOEA's default)."""
    curve_tasks: int = 100
    """Held-out tasks the learning curves are measured on (the first ones of the held-out set)."""
    curve_every: int = 10
    """Rollouts between two points of the learning curves."""
    tensorboard: bool = True
    """Write TensorBoard logs to <out>/tensorboard (needs the tensorboard package)."""
    torch_threads: int = 1
    """Torch CPU threads per run (small MLPs run fastest on one)."""
    quick: bool = False
    """Tiny run for tests: 1 seed, 512 steps per profile, 8 lanes x 32 steps, 2 epochs, 3 training and 20 held-out tasks."""
    progress: bool = True
    """Show a progress bar."""
    overwrite: bool = False
    """Allow writing into a directory that already holds a finished run."""

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"--algo must be one of {sorted(ALGOS)}, got {self.algo!r}")
        core.obs_dim(self.obs_mode)
        if self.stability not in core.STABILITY_MODES:
            raise ValueError(f"--stability must be one of {core.STABILITY_MODES}, got {self.stability!r}")
        if self.vec not in VEC_KINDS:
            raise ValueError(f"--vec must be one of {VEC_KINDS}, got {self.vec!r}")
        if not (self.budget_minutes >= 0 and math.isfinite(self.budget_minutes)):
            raise ValueError(f"--budget-minutes must be a finite number >= 0, got {self.budget_minutes}")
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
            "curve_tasks",
            "curve_every",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(self, name)}")
        if self.jobs < 0 or self.weight_set < 0:
            raise ValueError("--jobs and --weight-set must be >= 0")
        for name in ("learning_rate", "clip_range"):
            if not (getattr(self, name) > 0 and math.isfinite(getattr(self, name))):
                raise ValueError(f"--{name.replace('_', '-')} must be a positive finite number, got {getattr(self, name)}")
        if not (0 < self.gamma <= 1 and 0 < self.gae_lambda <= 1 and math.isfinite(self.log_std_init) and self.ent_coef >= 0):
            raise ValueError("--gamma and --gae-lambda must be in (0, 1], --log-std-init finite, --ent-coef >= 0")
        if not self.net_arch or min(self.net_arch) < 1:
            raise ValueError(f"--net-arch needs positive layer sizes, got {self.net_arch}")
        if not self.profiles and not self.weight_set:
            raise ValueError("--profiles needs at least one profile (or --weight-set)")

    @property
    def reach_cost(self) -> ReachCost | None:
        """The reach constraint as trained with (``None`` with --no-constrained)."""
        return replace(self.reach, gamma=self.gamma) if self.constrained else None


ALGOS = {"ppo": "PPO", "capql": "CAPQL"}
"""--algo values and their names in tables."""

QUICK: dict[str, Any] = dict(
    n_seeds=1,
    timesteps=512,
    n_envs=8,
    n_steps=32,
    n_epochs=2,
    batch_size=64,
    train_tasks=3,
    heldout_tasks=20,
    curve_tasks=10,
    curve_every=2,
    jobs=1,
)
"""What --quick sets (for tests); flags given explicitly still win."""
QUICK_CAPQL: dict[str, Any] = dict(learning_starts=128, chunk=256, buffer_size=10_000)
"""CAPQL's settings under --quick (a few updates within its 512 steps)."""
# The ppo.yml / capql.yml keys that are BaselineConfig (or CapqlSettings) fields of the same name (a
# subset of the keys the hyperparams reader knows, which also has rl-zoo3's policy, n_timesteps, vf_coef, ...).
_FROM_YAML = {
    "n_envs",
    "n_steps",
    "batch_size",
    "n_epochs",
    "gamma",
    "gae_lambda",
    "learning_rate",
    "ent_coef",
    "clip_range",
    "normalize",
}
_CAPQL_FROM_YAML = {"buffer_size", "learning_starts", "tau", "alpha", "gradient_updates"}


def _yaml_defaults(path: str | None, algo: str = "ppo", quick: bool = False) -> dict[str, Any]:
    """BaselineConfig fields from an rl-zoo3-format hyper-parameter file."""
    hp = load_hyperparams(path or default_file(algo))
    out: dict[str, Any] = {k: hp[k] for k in _FROM_YAML if k in hp}
    capql = {k: hp[k] for k in _CAPQL_FROM_YAML if k in hp}
    if capql or algo == "capql":
        out["capql"] = CapqlSettings(**{**capql, **(QUICK_CAPQL if quick else {})})
    if "n_timesteps" in hp:
        out["timesteps"] = int(float(hp["n_timesteps"]))
    pk = dict(hp.get("policy_kwargs") or {})
    if "log_std_init" in pk:
        out["log_std_init"] = float(pk.pop("log_std_init"))
    arch = pk.pop("net_arch", None)
    if isinstance(arch, dict):
        if arch.get("pi") != arch.get("vf"):
            raise ValueError("--hyperparams: policy and value networks must have the same net_arch here")
        arch = arch.get("pi")
    if arch is not None:
        out["net_arch"] = tuple(int(n) for n in arch)
    if pk:
        raise ValueError(f"--hyperparams: policy_kwargs {sorted(pk)} are not supported (log_std_init and net_arch are)")
    env_kwargs = dict(hp.get("env_kwargs") or {})
    if "obs_mode" in env_kwargs:
        out["obs_mode"] = env_kwargs.pop("obs_mode")
    if env_kwargs:
        raise ValueError(f"--hyperparams: env_kwargs {sorted(env_kwargs)} are not supported (obs_mode is)")
    return out


def parse_baseline_config(argv: list[str] | None) -> BaselineConfig:
    """The command line: the YAML's hyper-parameters and --quick set the defaults, other flags override them."""
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--hyperparams", default=None)
    pre.add_argument("--quick", action="store_true")
    pre.add_argument("--algo", default="ppo")
    known, _ = pre.parse_known_args(argv)
    if known.algo not in ALGOS:
        raise ValueError(f"--algo must be one of {sorted(ALGOS)}, got {known.algo!r}")
    defaults: dict[str, Any] = {
        **_yaml_defaults(known.hyperparams, known.algo, known.quick),
        "hyperparams": known.hyperparams,
        "algo": known.algo,
    }
    if known.quick:
        defaults.update(QUICK, quick=True)
    return tyro.cli(BaselineConfig, default=BaselineConfig(**defaults), args=argv, prog="rl_baseline.py", description=__doc__)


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


def weight_set(divisions: int) -> dict[str, np.ndarray]:
    """An even spread of weight vectors over the simplex (Das-Dennis, ``divisions`` per axis), named ``w<t>_<d>_<s>``."""
    out = {}
    for i in range(divisions + 1):
        for j in range(divisions + 1 - i):
            w = np.array([i, j, divisions - i - j], dtype=np.float64) / divisions
            out["w" + "_".join(f"{x:.2f}".rstrip("0").rstrip(".") for x in w)] = w
    return out


@dataclass(frozen=True)
class _Job:
    """One PPO run, as handed to a worker process."""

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


def _train_job(job: _Job, queue=None) -> dict:
    """Train one run and write its model(s); returns its summary and history."""
    import torch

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
        {"obs_mode": cfg.obs_mode, "stability": cfg.stability},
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
    from .capql import train_capql, write_capql_model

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
    import multiprocessing as mp
    import queue as queue_mod
    from concurrent.futures import ProcessPoolExecutor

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
    """Train PPO policies (per profile and seed, and the weight set), evaluate them and write the run directory."""
    if cfg.algo == "capql":
        require_morl()  # before anything is written
    profiles = load_profiles(cfg.profiles_file or None)  # the built-in ones without a file
    weights = {p: profile_weights(p, profiles) for p in cfg.profiles}
    weights.update(weight_set(cfg.weight_set) if cfg.weight_set else {})
    budget_s = _budget_s(cfg)
    out = Path(cfg.out)
    if (out / "front.csv").exists() and not cfg.overwrite:
        raise ValueError(f"{out} already holds a finished run; pass --overwrite or choose another --out")
    spec, objective = ArmSpec(), core.ObjectiveConfig(stability=cfg.stability)
    train_tasks, heldout_tasks = _tasks(cfg, spec)

    import torch
    from stable_baselines3 import __version__ as sb3_version
    from tqdm.auto import tqdm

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

    seeds = [cfg.seed + i for i in range(cfg.n_seeds)]
    runs = [(p, seed) for p in weights for seed in seeds] if cfg.algo == "ppo" else [("capql", seed) for seed in seeds]
    n_procs = min(cfg.jobs or os.cpu_count() or 1, len(runs))
    # The runs go in rounds of n_procs at once; each round gets an equal share of the wall clock,
    # so the whole side fits the budget (3 runs on 2 processes: 2 rounds of budget / 2).
    per_run_s = budget_s / math.ceil(len(runs) / n_procs) if budget_s else None
    curve = tuple(heldout_tasks[: cfg.curve_tasks])
    w_of = {p: tuple(map(float, w)) for p, w in weights.items()}
    models = out / "models"
    tb = None if tb_dir is None else str(tb_dir)
    if cfg.algo == "ppo":
        jobs = [
            _Job(f"{p}_s{seed}", p, seed, w_of[p], cfg, per_run_s, str(models / f"{p}_s{seed}.zip"), tb, curve)
            for p, seed in runs
        ]
        # (id, profile, seed, weights, the job that trained it, its model file)
        members = [(j.rid, j.profile, j.seed, j.weights, i, Path(j.model_path)) for i, j in enumerate(jobs)]
    else:
        # one CAPQL per seed; its learning curve is read out at the balanced preference (or the first one asked for)
        on = "balanced" if "balanced" in w_of else next(iter(w_of))
        readout = {s: tuple((p, w, str(models / f"{p}_s{s}.safetensors")) for p, w in w_of.items()) for s in seeds}
        jobs = [_Job(f"capql_s{s}", on, s, w_of[on], cfg, per_run_s, "", None, curve, readout[s]) for s in seeds]
        members = [(f"{p}_s{j.seed}", p, j.seed, w, i, Path(path)) for i, j in enumerate(jobs) for p, w, path in j.readout]
    bar = tqdm(
        total=len(runs) * cfg.timesteps,
        unit="step",
        unit_scale=True,
        disable=not cfg.progress,
        dynamic_ncols=True,
        file=sys.stderr,
    )
    started = time.perf_counter()
    trained = _run_jobs(jobs, n_procs, bar)
    bar.close()
    wall = time.perf_counter() - started

    policies = [load_rl_policy(path, spec=spec, name=rid) for rid, *_, path in members]
    ev_train = evaluate_policies(policies, train_tasks, spec, objective)
    ev_held = evaluate_policies(policies, heldout_tasks, spec, objective)
    lo, hi = wilson_interval(ev_held.success.sum(axis=1), len(heldout_tasks))
    history = [{"id": j.rid, "profile": j.profile, "seed": j.seed, **row} for j, r in zip(jobs, trained) for row in r["history"]]
    rows = []
    for i, (rid, profile, seed, w, k, _) in enumerate(members):
        r = trained[k]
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
                "env_steps": r["env_steps"],
                "wall_clock_s": f"{r['wall_clock_s']:.3f}",
                "stopped_by": r["stopped_by"],
                **{f"heldout_{k}": repr(float(v)) for k, v in zip(core.OBJECTIVE_NAMES, ev_held.objectives[i])},
                "heldout_success_low": f"{lo[i]:.6g}",
                "heldout_success_high": f"{hi[i]:.6g}",
            }
        )
    write_csv(out / "history.csv", PPO_HISTORY_COLUMNS, history)
    env_steps = sum(r["env_steps"] for r in trained)
    config: dict[str, Any] = {
        "kind": "ppo",
        "algo": cfg.algo,
        "algo_name": ALGOS[cfg.algo],
        "config": asdict(cfg),
        "arch": {"obs_mode": cfg.obs_mode, "policy": "MlpPolicy", "net_arch": list(cfg.net_arch), "activation": "tanh"}
        if cfg.algo == "ppo"
        else {"obs_mode": cfg.obs_mode, "policy": "CAPQL Policy(obs, w)", "net_arch": list(cfg.net_arch), "activation": "relu"},
        "reach": cfg.reach_cost.to_dict() if cfg.reach_cost else None,
        "spec": spec.to_dict(),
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
    write_json(out / "config.json", config)
    write_csv(out / "front.csv", PPO_FRONT_COLUMNS, rows)
    figure = None
    try:
        figure = write_learning_curves(out, history, ALGOS[cfg.algo])
    except Exception as exc:  # a figure must not cost the run
        print(f"warning: learning curves not drawn ({exc})", file=sys.stderr)
    write_text(
        out / "summary.md", _summary(out, cfg, config, rows, ev_train, ev_held, len(train_tasks), len(heldout_tasks), figure)
    )
    print(f"run written to {out}/ ({len(rows)} {ALGOS[cfg.algo]} policies, {config['env_steps']:,} env steps, {wall:.1f} s)")
    return out


def _morl_version(cfg: BaselineConfig) -> dict:
    if cfg.algo != "capql":
        return {}
    from importlib.metadata import version

    return {"morl_baselines": version("morl-baselines")}


def _ms(values) -> str:
    v = np.asarray(values, dtype=float)
    return f"{v.mean():.3g} ± {v.std(ddof=1):.2g}" if len(v) > 1 else f"{v[0]:.3g}"


def _summary(out, cfg, config, rows, ev_train, ev_held, n_train, n_held, figure) -> str:
    reach = config["reach"]
    if cfg.algo == "ppo":
        learner = (
            f'SB3 {config["versions"]["stable_baselines3"]} `PPO("MlpPolicy")` {list(cfg.net_arch)} tanh, obs mode '
            f"`{cfg.obs_mode}`, stability `{cfg.stability}`, {cfg.n_envs} lanes ({cfg.vec}), "
            f"VecNormalize {'on' if cfg.normalize else 'off'}, γ {cfg.gamma}, log-std₀ {cfg.log_std_init}; "
            f"{len(rows)} runs"
        )
    else:
        c = cfg.capql
        learner = (
            f"morl-baselines {config['versions']['morl_baselines']} CAPQL (SAC conditioned on the preference) "
            f"{list(cfg.net_arch)}, obs mode `{cfg.obs_mode}`, stability `{cfg.stability}`, γ {cfg.gamma}, α {c.alpha}, "
            f"batch {cfg.batch_size}, {c.learning_starts} random steps first; {len(config['runs'])} runs (one per seed), "
            f"read out at {len(rows) // max(len(config['runs']), 1)} preferences,"
        )
    lines = [
        f"# {ALGOS[cfg.algo]} baseline `{out.name}`",
        "",
        f"{learner} on {config['jobs']} process(es) in {config['wall_clock_s']:.1f} s ({config['env_steps']:,} env steps)"
        + (f"; budget {config['budget_s']:.0f} s in all." if config["budget_s"] else "."),
        "",
        "Reach constraint: "
        + (
            "none (the bare scalarised reward)."
            if reach is None
            else f"{'Lagrangian multiplier' if reach['lagrangian'] else 'fixed'} cost {reach['distance']} × distance left "
            f"per step, success bonus {reach['success_bonus']}, terminal {reach['terminal']}, progress {reach['progress']}."
        ),
        "",
        f"Evaluated deterministically (unshaped objectives) on {n_train} training and {n_held} held-out tasks; held-out "
        "success with its 95 % Wilson interval:",
        "",
        "| id | f_time | f_distance | f_stability | train success | held-out success | env steps | stopped by |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for i, r in enumerate(rows):
        o = ev_held.objectives[i]
        lines.append(
            f"| {r['id']} | {o[0]:.1f} | {o[1]:.4f} | {o[2]:.3f} | {ev_train.success_rate[i]:.0%} | "
            f"{ev_held.success_rate[i]:.1%} ({float(r['heldout_success_low']):.1%}–{float(r['heldout_success_high']):.1%}) | "
            f"{r['env_steps']:,} | {r['stopped_by']} |"
        )
    by_profile: dict[str, list[int]] = {}
    for i, r in enumerate(rows):
        by_profile.setdefault(r["profile"], []).append(i)
    if any(len(v) > 1 for v in by_profile.values()):
        lines += [
            "",
            "Per profile over seeds (mean ± sd, held-out objectives):",
            "",
            "| profile | seeds | f_time | f_distance | f_stability | held-out success |",
            "|---|---|---|---|---|---|",
        ]
        for p, idx in by_profile.items():
            o = ev_held.objectives[idx]
            lines.append(
                f"| {p} | {len(idx)} | {_ms(o[:, 0])} | {_ms(o[:, 1])} | {_ms(o[:, 2])} | "
                f"{_ms(ev_held.success_rate[idx] * 100)} % |"
            )
    if figure is not None:
        lines += ["", f"![learning curves]({figure.relative_to(out)})"]
    return "\n".join(lines) + "\n"


def write_learning_curves(out: Path, history: list[dict], algo: str = "PPO") -> Path | None:
    """``figures/learning_curves.png``: held-out success and unshaped return against env steps and
    wall clock, one line per run, a colour per profile."""
    from ..report.figures import new_figure, save_figure

    points = [h for h in history if h.get("heldout_success") is not None and np.isfinite(float(h["heldout_success"]))]
    if not points:
        return None
    fig = new_figure(11.0, 7.0)
    axes = fig.subplots(2, 2)
    colours: dict[str, str] = {}
    for rid in dict.fromkeys(h["id"] for h in points):
        rs = [h for h in points if h["id"] == rid]
        c = colours.setdefault(rs[0]["profile"], f"C{len(colours) % 10}")
        label = (
            rs[0]["profile"] if sum(1 for k in colours if k == rs[0]["profile"]) and rid.endswith(f"s{rs[0]['seed']}") else None
        )
        for row, key in enumerate(("heldout_success", "heldout_return")):
            for col, x in enumerate(("env_steps", "wall_clock_s")):
                axes[row, col].plot(
                    [float(h[x]) for h in rs],
                    [float(h[key]) for h in rs],
                    color=c,
                    alpha=0.8,
                    label=label if (row, col) == (0, 0) else None,
                )
    for col, x in enumerate(("env steps", "wall clock (s)")):
        axes[1, col].set_xlabel(x)
    axes[0, 0].set_ylabel("held-out success")
    axes[1, 0].set_ylabel("held-out return (unshaped)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    uniq = dict(zip(labels, handles))
    axes[0, 0].legend(uniq.values(), uniq.keys(), fontsize=8)
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    fig.suptitle(f"{algo} learning curves (deterministic policy on held-out tasks; one line per seed)", fontsize=10)
    path = out / "figures" / "learning_curves.png"
    path.parent.mkdir(exist_ok=True)
    save_figure(fig, path)
    return path


def main(argv: list[str] | None = None) -> int:
    """``rl_baseline.py`` / ``assistive-arm ppo``: exit 0 written, 2 bad input."""
    try:
        cfg = parse_baseline_config(argv)
        run_baseline(cfg)
    except (ValueError, OSError, KeyError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0
