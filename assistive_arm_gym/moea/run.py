"""A training run of the multi-population NSGA-II: config and presets, run directory, progress,
checkpoints, the final float64 report.

    python training/moea_ffnn.py                        # the paper preset (Table 2)
    python training/moea_ffnn.py --quick --out runs/q   # tiny, for a smoke test
    python training/moea_ffnn.py --resume runs/paper    # continue a stopped run
    python training/moea_ffnn.py --backend ray          # each island a Ray actor ([distributed] extra)
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import sys
import time
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import tyro

from .. import core
from ..arm import ArmSpec
from ..core import MAX_EPISODE_STEPS
from ..indicators import HV_REF, HV_SCALE, non_dominated
from ..network import FFNNArch, write_controller
from ..profiles import load_profiles, select_index
from ..reference import reference_family
from ..runs import (
    MOEA_FRONT_COLUMNS,
    RunError,
    lock_run_dir,
    machine_info,
    read_config,
    read_tasks,
    write_csv,
    write_heldout,
    write_json,
    write_reference,
    write_tasks,
)
from ..signals import StopSignals
from ..tasks import make_run_tasks
from .islands import IslandSearch, SearchSettings
from .problem import ControllerProblem

__all__ = ["TrainConfig", "BACKENDS", "PRESETS", "QUICK", "preset_config", "parse_train_config", "train", "main"]


BACKENDS = ("local", "ray")


@dataclass(frozen=True)
class TrainConfig:
    """Multi-population NSGA-II over FFNN controller weights (defaults: the paper's Table 2)."""

    out: str = "runs/paper"
    """Run directory to write (created; an existing finished run is refused unless --overwrite)."""
    preset: str = "paper"
    """Named settings to start from: 'paper' (Table 2), 'best' (the same budget split as measured best) or 'gentle'
    (a minimum-jerk primitive for a full glass). Explicit flags override a preset's values."""
    resume: str | None = None
    """Continue the stopped run in this directory (its config.json and checkpoint.pkl) instead of starting one."""
    seed: int = 0
    """Seed of everything: islands' generators, training-task sampling."""
    search: Annotated[SearchSettings, tyro.conf.OmitArgPrefixes] = field(default_factory=SearchSettings)
    """How the islands search."""
    train_tasks: int = 16
    """K training tasks: the paper's P1 plus K-1 sampled from the workspace."""
    cover_tasks: bool = False
    """Choose the K-1 training tasks to cover the workspace (farthest-point among many samples) instead of at random."""
    heldout_tasks: int = 200
    """Held-out tasks every front member is tested on (sampled with heldout_seed)."""
    heldout_seed: int = 1_000_003
    """Seed of the held-out tasks, apart from the training seed."""
    hidden: int = 8
    """Hidden units of the FFNN."""
    obs_mode: str = "paper"
    """Controller input: 'paper' (goal - hand, 3 values), 'joints' (adds joint angles and hand), 'motion' (goal - hand,
    hand velocity, previous action) or 'motion_joints' (motion plus joint angles)."""
    action_mode: str = "joint"
    """What the outputs command: 'joint' (increments, the paper's), 'hand_velocity' or 'hand_acceleration' (Cartesian,
    through the Jacobian), or 'minimum_jerk' (the first output chooses a minimum-jerk motion's duration and ending)."""
    stability: str = "paper"
    """The stability objective: 'paper' (eq. 7 as read here) or 'smooth' (root integrated squared jerk, peak acceleration,
    arrival speed)."""
    weight_bound: float = 4.0
    """Each weight is searched in [-bound, bound]."""
    checkpoint_interval: int = 10
    """Generations between checkpoints (a checkpoint of a paper-scale run takes ~0.3 s)."""
    workers: int = 0
    """Processes evaluating controller shards; 0: one per CPU core. With --backend ray and no --ray-address: the CPUs
    of the local Ray runtime."""
    backend: str = "local"
    """Where the islands run: 'local' (this process, offspring evaluated by --workers processes) or 'ray' (each island
    a Ray actor evaluating its own offspring; needs pip install -e '.[distributed]'). Same seed, same front on both."""
    ray_address: str | None = None
    """With --backend ray: a running Ray cluster to join ('auto', or HEAD:6379); default: start a local Ray runtime."""
    ray_shards: int = 0
    """With --backend ray: split each island's evaluation into this many Ray tasks of one CPU each (for islands larger
    than a core can evaluate quickly); 0 or 1: each island's actor evaluates its own offspring. Same front either way."""
    max_steps: int = MAX_EPISODE_STEPS
    """Steps per episode before truncation."""
    quick: bool = False
    """Tiny run for tests and smoke checks (islands 60/60/40, 16 generations, 2 tasks, 20 held-out); explicit flags still win."""
    progress: bool = True
    """Show a progress bar."""
    figures: bool = True
    """Write the paper's figures into figures/ at the end (about 5-10 s)."""
    overwrite: bool = False
    """Allow writing into a run directory that already holds a finished run."""
    budget_minutes: float = 0.0
    """Wall-clock budget of the search; it then finishes as if --generations were reached. 0: none.
    For equal-budget comparisons (training/compare.py); a budget makes the generation count machine-dependent."""
    stop_after: int = 0
    """Stop (as on Ctrl-C, with a checkpoint) after this many generations; 0: run to the end. For testing resume."""

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise ValueError(f"--preset must be one of {sorted(PRESETS)}, got {self.preset!r}")
        for name in ("train_tasks", "heldout_tasks", "hidden", "max_steps", "checkpoint_interval"):
            if getattr(self, name) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(self, name)}")
        if self.backend not in BACKENDS:
            raise ValueError(f"--backend must be one of {BACKENDS}, got {self.backend!r}")
        if (self.ray_address or self.ray_shards) and self.backend != "ray":
            raise ValueError("--ray-address and --ray-shards need --backend ray")
        if self.ray_shards < 0:
            raise ValueError(f"--ray-shards must be >= 0, got {self.ray_shards}")
        if self.workers < 0 or self.stop_after < 0:
            raise ValueError(f"--workers and --stop-after must be >= 0, got {self.workers} and {self.stop_after}")
        if not (self.budget_minutes >= 0 and np.isfinite(self.budget_minutes)):
            raise ValueError(f"--budget-minutes must be a finite number >= 0, got {self.budget_minutes}")
        if not (self.weight_bound > 0 and np.isfinite(self.weight_bound)):
            raise ValueError(f"--weight-bound must be a positive finite number, got {self.weight_bound}")
        core.obs_dim(self.obs_mode)
        core.check_action_mode(self.action_mode)
        if self.stability not in core.STABILITY_MODES:
            raise ValueError(f"--stability must be one of {core.STABILITY_MODES}, got {self.stability!r}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        """The config a run recorded in ``config.json`` (lists back to tuples)."""
        names = {f.name for f in fields(cls)}
        own: dict[str, Any] = {k: v for k, v in d.items() if k in names}
        search: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in dict(own.get("search", {})).items()}
        return cls(**dict(own, search=SearchSettings(**search)))


PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    "best": {
        "search": {
            "islands": (70, 70, 70),
            "strategies": ("sbx_pm1",) * 3,
            "generations": 533,
            "init_scale": 0.1,
            "ranks_on": ("td", "ds", "ts"),
        }
    },
    "gentle": {
        "search": {"islands": (105, 105), "strategies": ("sbx_pm1",) * 2, "generations": 533},
        "action_mode": "minimum_jerk",
        "stability": "smooth",
        "cover_tasks": True,
        "train_tasks": 12,
        "heldout_tasks": 500,
    },
}
"""Named starting points for a run: overrides of :class:`TrainConfig`'s defaults (``search``
holds overrides of :class:`SearchSettings`).

* ``paper``: the paper's Table 2 (3 islands of 500, 500, 400 for 80 generations) and controller.
* ``best``: the same 112,000 evaluations and the same 59-weight controller, split as measured
  best (``bench/search.py``): 3 islands of 70 for 533 generations, polynomial mutation on every
  child, first weights drawn in [-0.1, 0.1] (small weights start gentle; the stability end of the
  front is where the hypervolume was lost), each island ranking on one pair of objectives
  (time-distance, distance-stability, time-stability: each pushes the ends of its pair, which set
  the hypervolume; the archive joins them into the three-objective front).
* ``gentle``: the controller for a full glass. The network chooses the duration, arrival speed
  and time scaling of a minimum-jerk primitive (``action_mode="minimum_jerk"``), judged by the
  smooth stability measure, on 12 training tasks that cover the workspace, tested on 500
  held-out tasks; the same 210 x 533 evaluations as ``best``, as 2 islands of 105 (one per
  core).
"""

QUICK: dict[str, Any] = {
    "search": {"islands": (60, 60, 40), "generations": 16, "migration_interval": 2, "migration_count": 3},
    "train_tasks": 2,
    "heldout_tasks": 20,
    "checkpoint_interval": 2,
}
"""What ``--quick`` changes on top of the preset (for tests and smoke checks); a preset with
another number of islands keeps it, with the same 160 individuals split evenly."""


def _apply(cfg: TrainConfig, overrides: dict[str, Any]) -> TrainConfig:
    search = replace(cfg.search, **overrides.get("search", {}))
    return replace(cfg, **{k: v for k, v in overrides.items() if k != "search"}, search=search)


def preset_config(preset: str = "paper", quick: bool = False) -> TrainConfig:
    """The config of ``preset`` (with ``--quick`` applied on top) before any explicit flag."""
    if preset not in PRESETS:
        raise ValueError(f"--preset must be one of {sorted(PRESETS)}, got {preset!r}")
    cfg = _apply(TrainConfig(preset=preset), PRESETS[preset])
    if not quick:
        return cfg
    quick_cfg = {**QUICK, "search": dict(QUICK["search"])}
    n = len(cfg.search.islands)
    if n != len(QUICK["search"]["islands"]):
        total = sum(QUICK["search"]["islands"])
        quick_cfg["search"]["islands"] = tuple(total // n + (i < total % n) for i in range(n))
    return _apply(replace(cfg, quick=True), quick_cfg)


_RESUME_FLAGS = (
    "--resume",
    "--progress",
    "--no-progress",
    "--figures",
    "--no-figures",
    "--backend",
    "--ray-address",
    "--ray-shards",
    "--workers",
)
"""What may go with --resume: everything else is the recorded run's."""
_VOLATILE = ("out", "resume", "progress", "figures", "overwrite", "stop_after", "workers", "backend", "ray_address", "ray_shards")
"""TrainConfig fields that do not change what a run computes (left out of its fingerprint)."""


def run_fingerprint(config: dict, tasks: dict) -> str:
    """SHA-256 of a run's settings (``config.json``'s ``config`` without :data:`_VOLATILE`) and its
    tasks (``tasks.json``): stored in every checkpoint, checked on ``--resume``."""
    import hashlib

    settings = {k: v for k, v in config.items() if k not in _VOLATILE}
    text = json.dumps({"config": settings, "tasks": tasks}, sort_keys=True, default=list)
    return hashlib.sha256(text.encode()).hexdigest()


def _dir_fingerprint(out: Path, config: dict) -> str:
    """:func:`run_fingerprint` of ``config`` and the run directory's ``tasks.json`` as written."""
    return run_fingerprint(config, json.loads((out / "tasks.json").read_text()))


def parse_train_config(argv: list[str]) -> TrainConfig:
    """Parse the command line: ``--preset`` and ``--quick`` choose the defaults, other flags override them."""
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--preset", default="paper")
    pre.add_argument("--quick", action="store_true")
    pre.add_argument("--no-quick", dest="quick", action="store_false")
    known, _ = pre.parse_known_args(argv)
    if any(a == "--resume" or a.startswith("--resume=") for a in argv):
        ignored = [a for a in argv if a.startswith("--") and a.split("=")[0] not in _RESUME_FLAGS]
        if ignored:
            raise ValueError(
                f"--resume continues a run with the settings it recorded; {', '.join(ignored)} would not be applied "
                "(start a new run with them instead)"
            )
    default = preset_config(known.preset, known.quick)
    return tyro.cli(
        TrainConfig,
        default=default,
        args=argv,
        prog="moea_ffnn.py",
        description="Evolve a Pareto set of FFNN arm controllers with multi-population NSGA-II.",
    )


def _bar(total: int, initial: int, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, unit="gen", disable=not enabled, dynamic_ncols=True, file=sys.stderr)


def train(cfg: TrainConfig) -> Path:
    """Run (or, with ``cfg.resume``, resume) a search and write the run directory; returns its path.

    Exits with a checkpoint on Ctrl-C/SIGTERM (raises ``KeyboardInterrupt`` afterwards).
    """
    with lock_run_dir(cfg.resume or cfg.out):
        return _train(cfg)


def _train(cfg: TrainConfig) -> Path:
    started = time.perf_counter()
    if cfg.backend == "ray":
        from .ray_backend import require_ray

        require_ray()  # before anything is written
    if cfg.resume:
        out = Path(cfg.resume)
        if not (out / "checkpoint.pkl").is_file():
            raise FileNotFoundError(f"{out}: no checkpoint.pkl to resume from")
        saved = read_config(out)
        cfg = replace(
            TrainConfig.from_dict(saved["config"]),
            stop_after=0,
            progress=cfg.progress,
            figures=cfg.figures,
            resume=cfg.resume,
            backend=cfg.backend,
            ray_address=cfg.ray_address,
            ray_shards=cfg.ray_shards,
            workers=cfg.workers,
        )
        try:
            search = IslandSearch.load(out / "checkpoint.pkl")
        except Exception as exc:  # a truncated or foreign pickle raises anything
            raise RunError(
                f"{out}/checkpoint.pkl cannot be read ({type(exc).__name__}: {str(exc)[:200]}); it is cut short or not "
                "a checkpoint of this project; start a new run with --overwrite"
            ) from None
        if not isinstance(search, IslandSearch):
            raise RunError(f"{out}/checkpoint.pkl holds a {type(search).__name__}, not a search checkpoint")
        train_tasks, heldout = read_tasks(out)
        expected = getattr(search, "fingerprint", None)
        found = _dir_fingerprint(out, saved["config"])
        if expected is not None and expected != found:
            raise RunError(
                f"{out}: checkpoint.pkl was not written by the run whose config.json and tasks.json are here "
                "(their settings or tasks differ); nothing was resumed"
            )
        wall_before = float(search.history[-1].get("wall_s", 0.0)) if search.history else 0.0
    else:
        out = Path(cfg.out)
        if (out / "front.csv").exists() and not cfg.overwrite:
            raise FileExistsError(f"{out} already holds a finished run; pass --overwrite or choose another --out")
        if (out / "checkpoint.pkl").exists() and not cfg.overwrite:
            raise FileExistsError(
                f"{out} holds an interrupted run (checkpoint.pkl); continue it with --resume {out}, "
                "or pass --overwrite to start afresh"
            )
        out.mkdir(parents=True, exist_ok=True)
        _mark_overwritten(out)
        for p in (out / "front.csv", out / "selected.json", out / "summary.md", out / "checkpoint.pkl"):
            p.unlink(missing_ok=True)
        spec = ArmSpec()
        arch = FFNNArch(obs_mode=cfg.obs_mode, hidden=cfg.hidden, action_mode=cfg.action_mode)
        train_tasks, heldout = make_run_tasks(
            cfg.seed, cfg.train_tasks, cfg.heldout_tasks, cfg.heldout_seed, spec, cover=cfg.cover_tasks
        )
        problem = ControllerProblem(
            train_tasks,
            arch,
            spec,
            core.ObjectiveConfig(stability=cfg.stability),
            cfg.weight_bound,
            cfg.max_steps,
        )
        search = IslandSearch(problem, cfg.search, seed=cfg.seed)
        wall_before = 0.0
        write_tasks(out, train_tasks, heldout)
        _write_config(out, cfg, search, status="running")
        search.fingerprint = _dir_fingerprint(out, read_config(out)["config"])

    search.problem.workers = cfg.workers or (os.cpu_count() or 1)  # not part of what a run computes: this session's
    search.problem.start_workers()  # fork before Ray (or anything else) starts threads
    try:
        if cfg.backend == "ray":
            _start_ray_backend(out, cfg, search)
        return _loop(out, cfg, search, heldout, wall_before, started)
    finally:
        search.backend.close()
        search.problem.close()


def _mark_overwritten(out: Path) -> None:
    """Before --overwrite deletes a run's files, its config.json stops saying "finished" (a kill -9
    in between must not leave a finished run without its front)."""
    if not (out / "config.json").is_file():
        return
    try:
        write_json(out / "config.json", dict(read_config(out), status="overwritten"))
    except (RunError, ValueError):  # not a config this project can read: it goes
        (out / "config.json").unlink()


def _start_ray_backend(out: Path, cfg: TrainConfig, search: IslandSearch) -> None:
    """One Ray actor per island; ``ray_actors.json`` says where they run (address, process ids)."""
    from .ray_backend import RayIslands, start_ray

    if not (out / "checkpoint.pkl").exists():  # a lost actor must leave something to resume from
        search.save(out / "checkpoint.pkl")
    ray = start_ray(cfg.ray_address, None if cfg.ray_address else (cfg.workers or None))
    backend = RayIslands(search, cfg.ray_shards)
    search.use_backend(backend)
    write_json(
        out / "ray_actors.json",
        {
            "address": ray.get_runtime_context().gcs_address,
            "cluster_cpus": ray.cluster_resources().get("CPU"),
            "pids": backend.pids,
        },
    )


def _loop(out: Path, cfg: TrainConfig, search: IslandSearch, heldout, wall_before: float, started: float) -> Path:
    total = search.settings.total_generations
    bar = _bar(total, search.generation, cfg.progress)
    t_run = time.perf_counter()
    evals_start = search.evaluations
    interrupted = False
    checkpointed = search.generation if (out / "checkpoint.pkl").exists() else None
    with StopSignals(second_raises=True) as stop, _lost_islands(out, search, lambda: checkpointed):
        stopping = False
        while search.generation < total:
            n = search.generation + 1
            checkpoint = n % cfg.checkpoint_interval == 0 or n == total
            # The next generation may start during this one unless this one ends in a checkpoint or a stop.
            stop_planned = bool(cfg.stop_after and cfg.stop_after <= n)
            row = search.step(ahead=not (checkpoint or stop_planned or stopping or stop.received is not None))
            row["wall_s"] = round(wall_before + time.perf_counter() - t_run, 4)
            dt = max(time.perf_counter() - t_run, 1e-9)
            bar.set_postfix(
                hv=f"{row['hypervolume']:.4f}",
                front=row["front_size"],
                evals_per_s=f"{(search.evaluations - evals_start) / dt:.0f}",
            )
            bar.update(1)
            interrupted = interrupted or bool(
                stop.received is not None or (cfg.stop_after and cfg.stop_after <= search.generation < total)
            )
            over_budget = bool(cfg.budget_minutes and row["wall_s"] >= 60.0 * cfg.budget_minutes)
            stopping = stopping or interrupted or over_budget
            if stopping and search.in_flight:
                continue  # the generation already under way is finished (and kept) before stopping
            if stopping or checkpoint:
                t = time.perf_counter()
                search.save(out / "checkpoint.pkl")
                search.add_time({"checkpoint": time.perf_counter() - t})
                _write_history(out, search.history)
                checkpointed = search.generation
            if stopping:
                break
    bar.close()
    if interrupted:
        print(
            f"stopped after generation {search.generation}; checkpoint written. Resume with:\n"
            f"  python training/moea_ffnn.py --resume {out}",
            file=sys.stderr,
        )
        raise KeyboardInterrupt
    search_wall = wall_before + time.perf_counter() - t_run
    _finish(out, cfg, search, heldout, search_wall)
    return out


@contextlib.contextmanager
def _lost_islands(out: Path, search: IslandSearch, checkpointed):
    """Turn a lost Ray actor into an :class:`IslandLost` that says what is left to resume from."""
    try:
        yield
    except Exception as exc:
        from .ray_backend import IslandLost

        if not isinstance(exc, IslandLost):
            raise
        gen = checkpointed()
        left = (
            f"the last checkpoint (generation {gen}) is intact: continue with python training/moea_ffnn.py --resume {out}"
            if gen is not None
            else "no checkpoint was written; start the run again"
        )
        raise IslandLost(f"{exc} during generation {search.generation + 1}; {left}") from None


def _write_config(out: Path, cfg: TrainConfig, search: IslandSearch, status: str, extra: dict | None = None) -> None:
    p = search.problem
    d = {
        "kind": "moea",
        "config": cfg.to_dict(),
        "arch": asdict(p.arch),
        "spec": p.spec.to_dict(),
        "objective": p.cfg.to_dict(),
        "hv_normalisation": {"scale": HV_SCALE.tolist(), "ref_point": HV_REF.tolist()},
        "n_params": p.arch.n_params,
        "status": status,
        "machine": machine_info(),
    }
    d.update(extra or {})
    write_json(out / "config.json", d)


def _write_history(out: Path, history: list[dict]) -> None:
    if history:
        write_csv(out / "history.csv", list(history[0]), history)


def _finish(out: Path, cfg: TrainConfig, search: IslandSearch, heldout, search_wall: float) -> None:
    """The float64 report: front, controller files, profile picks, held-out and reference files, figures, summary."""
    from ..report.summary import write_summary

    p = search.problem
    arc = search.archive
    assert arc is not None
    t0 = time.perf_counter()
    # Report exact (float64) objectives: the search ranked on the float32 fast path.
    X, F = np.zeros((0, p.n_var)), np.zeros((0, 3))
    success = np.zeros((0, len(p.tasks)), bool)
    island = generation = np.zeros(0, int)
    held = None
    if len(arc.X):
        ev = p.evaluation(arc.X, p.tasks, dtype=np.float64)
        idx = np.flatnonzero(ev.constraint <= 0)
        idx = np.sort(idx[non_dominated(ev.objectives[idx])])
        X, F, success = arc.X[idx], ev.objectives[idx], ev.success[idx]
        island, generation = arc.island[idx], arc.generation[idx]
    if len(X):
        held = p.evaluation(X, heldout, dtype=np.float64)
    heldout_rate = held.success_rate if held is not None else np.zeros(0)
    ids = [f"c{i:04d}" for i in range(len(X))]
    _write_controllers(out, cfg, p, X, ids, F, success, heldout_rate, island, generation)
    rows = [
        {
            "id": cid,
            **{k: repr(float(v)) for k, v in zip(core.OBJECTIVE_NAMES, F[i])},
            "train_success": f"{success[i].mean():.6g}",
            "heldout_success": f"{heldout_rate[i]:.6g}",
            "island": int(island[i]),
            "generation": int(generation[i]),
        }
        for i, cid in enumerate(ids)
    ]
    write_csv(out / "front.csv", MOEA_FRONT_COLUMNS, rows)
    selected = {}
    for name, prof in load_profiles().items() if len(F) else ():
        j = select_index(F, prof)
        selected[name] = {
            "id": ids[j],
            **dict(zip(core.OBJECTIVE_NAMES, map(float, F[j]))),
            "heldout_success": float(heldout_rate[j]),
            "method": prof["method"],
            "weights": prof["weights"],
        }
    write_json(out / "selected.json", selected)
    write_heldout(out, ids, held)
    write_reference(out, reference_family(heldout, spec=p.spec, cfg=p.cfg, max_steps=p.max_steps))
    report_s = time.perf_counter() - t0
    extra = {
        "wall_clock_s": round(search_wall, 3),
        "env_steps": int(p.steps),
        "evaluations": search.evaluations,
        "timings_s": {k: round(v, 3) for k, v in search.timings.items()},
        "evaluation_workers": p.workers if cfg.backend == "local" else None,
        "report_seconds": round(report_s, 3),
        "migrations": search.migrations,
    }
    _write_config(out, cfg, search, status="finished", extra=extra)
    _write_history(out, search.history)
    t1 = time.perf_counter()
    if cfg.figures:
        from ..report.files import write_figures

        try:
            write_figures(out, update_summary=False, pool=p.pool)  # figures/ first: the summary embeds them
        except Exception as exc:
            print(f"warning: figures not written: {exc}", file=sys.stderr)
    extra["figure_seconds"] = round(time.perf_counter() - t1, 3)
    write_summary(out, cfg, search, F, ids, success, heldout_rate, selected, extra, heldout)


def _write_controllers(
    out: Path,
    cfg: TrainConfig,
    p: ControllerProblem,
    X: np.ndarray,
    ids: list[str],
    F: np.ndarray,
    success: np.ndarray,
    heldout_rate: np.ndarray,
    island: np.ndarray,
    generation: np.ndarray,
) -> None:
    """Every front member's controller file, written into a fresh folder that then replaces
    ``controllers/`` whole (before front.csv names them), so no crash leaves a front pointing at
    files that are gone."""
    fresh = out / "controllers.new"
    shutil.rmtree(fresh, ignore_errors=True)
    fresh.mkdir()
    for i, cid in enumerate(ids):
        meta = dict(
            zip(core.OBJECTIVE_NAMES, map(float, F[i])),
            id=cid,
            run=str(out),
            island=int(island[i]),
            generation=int(generation[i]),
            train_success=float(success[i].mean()),
            heldout_success=float(heldout_rate[i]),
            seed=cfg.seed,
        )
        write_controller(fresh / f"{cid}.safetensors", X[i], p.arch, p.spec, **meta)
    old = out / "controllers"
    if old.exists():
        stale = out / "controllers.old"
        shutil.rmtree(stale, ignore_errors=True)
        os.replace(old, stale)
        os.replace(fresh, old)
        shutil.rmtree(stale, ignore_errors=True)
    else:
        os.replace(fresh, old)


def main(argv: list[str] | None = None) -> int:
    """``moea_ffnn.py`` / ``assistive-arm train``: exit 0 done, 2 bad input, 3 a Ray island lost, 130 interrupted."""
    from .ray_backend import IslandLost

    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        cfg = parse_train_config(argv)
        out = train(cfg)
    except KeyboardInterrupt:
        return 130
    except IslandLost as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 3
    except (FileExistsError, FileNotFoundError, RunError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a full disk, a read-only directory: every file is written atomically, none is half-written
        print(
            f"error: cannot write {exc.filename or 'the run directory'}: {exc.strerror or exc}; the files written before "
            "(the last checkpoint included) are intact",
            file=sys.stderr,
        )
        return 2
    print(f"run written to {out}/ (summary: {out}/summary.md)")
    return 0
