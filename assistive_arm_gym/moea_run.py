"""A training run of the multi-population NSGA-II: run directory, progress, checkpoints, report."""

from __future__ import annotations

import csv
import json
import os
import platform
import sys
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from . import core
from .arm import ArmSpec
from .controller import FFNN, FFNNArch, load_controller, save_controller
from .evaluator import MAX_EPISODE_STEPS, evaluate_population, rollout
from .moea import (HV_REF, HV_SCALE, STRATEGIES, ControllerProblem, GracefulInterrupt, IslandSearch, SearchSettings, dump_json,
                   non_dominated)
from .profiles import load_profiles, select_index
from .report import figures_section, write_figures
from .tasks import make_run_tasks, paper_task, tasks_from_json, tasks_to_json

__all__ = ["TrainConfig", "train", "select", "FRONT_COLUMNS"]

FRONT_COLUMNS = ["id", "f_time", "f_distance", "f_stability", "train_success", "heldout_success", "island", "generation"]


@dataclass
class TrainConfig:
    """Multi-population NSGA-II over FFNN controller weights (defaults: the paper's Table 2)."""

    out: str = "runs/paper"
    """Run directory to write (created; an existing finished run is refused unless --overwrite)."""
    seed: int = 0
    """Seed of everything: islands' generators, training-task sampling."""
    islands: tuple[int, ...] = (500, 500, 400)
    """Subpopulation sizes (paper: 500, 500, 400)."""
    strategies: tuple[str, ...] = ("sbx_pm", "explore", "gauss")
    """Each island's operators: sbx_pm (conservative), explore (high mutation), gauss (uniform crossover + Gaussian mutation)."""
    generations: int = 80
    """Generations (paper: 80)."""
    train_tasks: int = 16
    """K training tasks: the paper's P1 plus K-1 sampled from the workspace."""
    heldout_tasks: int = 200
    """Held-out tasks every front member is tested on (sampled with heldout_seed)."""
    heldout_seed: int = 1_000_003
    """Seed of the held-out tasks, apart from the training seed."""
    hidden: int = 8
    """Hidden units of the FFNN."""
    obs_mode: str = "paper"
    """Controller input: 'paper' (goal - hand, 3 values) or 'joints' (adds joint angles and hand)."""
    weight_bound: float = 4.0
    """Each weight is searched in [-bound, bound]."""
    init_scale: float = 1.0
    """First populations are drawn uniformly in [-init_scale, init_scale]."""
    migration_interval: int = 10
    """Generations between migrations (0: never)."""
    migration_count: int = 10
    """Individuals each island sends per migration."""
    topology: str = "ring"
    """Migration topology: 'ring' (island i -> i+1) or 'none'."""
    checkpoint_interval: int = 10
    """Generations between checkpoints (a checkpoint of a paper-scale run takes ~0.3 s)."""
    workers: int = 0
    """Processes evaluating controller shards; 0: one per CPU core."""
    max_steps: int = MAX_EPISODE_STEPS
    """Steps per episode before truncation."""
    quick: bool = False
    """Tiny run for tests and smoke checks (islands 60/60/40, 16 generations, 2 tasks, 20 held-out)."""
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

    def validate(self) -> None:
        if len(self.islands) != len(self.strategies):
            raise ValueError(f"--islands has {len(self.islands)} sizes but --strategies names {len(self.strategies)}")
        if any(n < 4 for n in self.islands):
            raise ValueError(f"every island needs at least 4 individuals, got {list(self.islands)}")
        unknown = set(self.strategies) - set(STRATEGIES)
        if unknown:
            raise ValueError(f"unknown strategies {sorted(unknown)}; known: {sorted(STRATEGIES)}")
        for name in ("generations", "train_tasks", "heldout_tasks", "hidden", "max_steps", "checkpoint_interval"):
            if getattr(self, name) < 1:
                raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(self, name)}")
        if self.budget_minutes < 0:
            raise ValueError("--budget-minutes must be >= 0")
        if self.weight_bound <= 0 or self.init_scale <= 0:
            raise ValueError("--weight-bound and --init-scale must be positive")
        core.obs_dim(self.obs_mode)

    def effective(self) -> "TrainConfig":
        """The config with --quick applied, validated."""
        self.validate()
        if not self.quick:
            return self
        d = asdict(self)
        d.update(islands=(60, 60, 40), generations=16, train_tasks=2, heldout_tasks=20, migration_interval=2,
                 migration_count=3, checkpoint_interval=2)
        return TrainConfig(**d)


def _config_from_json(d: dict) -> TrainConfig:
    names = {f.name for f in fields(TrainConfig)}
    d = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items() if k in names}
    return TrainConfig(**d)


def _bar(total: int, initial: int, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, unit="gen", disable=not enabled, dynamic_ncols=True, file=sys.stderr)


def train(cfg: TrainConfig, resume: str | None = None) -> Path:
    """Run (or resume) a search and write the run directory; returns its path.

    Exits with a checkpoint on Ctrl-C/SIGTERM (raises ``KeyboardInterrupt`` afterwards).
    """
    started = time.perf_counter()
    if resume:
        out = Path(resume)
        if not (out / "checkpoint.pkl").is_file():
            raise FileNotFoundError(f"{out}: no checkpoint.pkl to resume from")
        saved = json.loads((out / "config.json").read_text())
        cfg = _config_from_json(dict(saved["config"], stop_after=0, progress=cfg.progress, figures=cfg.figures))
        search = IslandSearch.load(out / "checkpoint.pkl")
        spec = search.problem.spec
        tasks = json.loads((out / "tasks.json").read_text())
        train_tasks, heldout = tasks_from_json(tasks["train"]), tasks_from_json(tasks["heldout"])
        wall_before = float(search.history[-1].get("wall_s", 0.0)) if search.history else 0.0
    else:
        cfg = cfg.effective()
        out = Path(cfg.out)
        if (out / "front.csv").exists() and not cfg.overwrite:
            raise FileExistsError(f"{out} already holds a finished run; pass --overwrite or choose another --out")
        out.mkdir(parents=True, exist_ok=True)
        for p in (out / "front.csv", out / "selected.json", out / "summary.md"):
            p.unlink(missing_ok=True)
        spec = ArmSpec()
        arch = FFNNArch(obs_mode=cfg.obs_mode, hidden=cfg.hidden)
        objective = core.ObjectiveConfig()
        train_tasks, heldout = make_run_tasks(cfg.seed, cfg.train_tasks, cfg.heldout_tasks, cfg.heldout_seed, spec)
        problem = ControllerProblem(train_tasks, arch, spec, objective, cfg.weight_bound, cfg.max_steps,
                                    workers=cfg.workers or (os.cpu_count() or 1))
        # SearchSettings' fields are TrainConfig fields of the same name.
        search = IslandSearch(problem, SearchSettings(**{f.name: getattr(cfg, f.name) for f in fields(SearchSettings)}))
        wall_before = 0.0
        dump_json(out / "tasks.json", {"train": tasks_to_json(train_tasks), "heldout": tasks_to_json(heldout)})
        _write_config(out, cfg, search, status="running")

    search.problem.start_workers()
    try:
        return _loop(out, cfg, search, train_tasks, heldout, wall_before, started)
    finally:
        search.problem.close()


def _loop(out, cfg, search, train_tasks, heldout, wall_before, started) -> Path:
    total = search.settings.generations
    bar = _bar(total, search.generation, cfg.progress)
    t_run = time.perf_counter()
    evals_start = search.evaluations
    interrupted = False
    with GracefulInterrupt() as stop:
        while search.generation < total:
            row = search.step()
            row["wall_s"] = round(wall_before + time.perf_counter() - t_run, 4)
            dt = max(time.perf_counter() - t_run, 1e-9)
            bar.set_postfix(hv=f"{row['hypervolume']:.4f}", front=row["front_size"],
                            evals_per_s=f"{(search.evaluations - evals_start) / dt:.0f}")
            bar.update(1)
            interrupted = bool(stop.requested or (cfg.stop_after and cfg.stop_after <= search.generation < total))
            over_budget = bool(cfg.budget_minutes and row["wall_s"] >= 60.0 * cfg.budget_minutes)
            if (interrupted or over_budget or search.generation % search.settings.checkpoint_interval == 0
                    or search.generation == total):
                search.save(out / "checkpoint.pkl")
                _write_history(out, search.history)
            if interrupted or over_budget:
                break
    bar.close()
    if interrupted:
        print(f"stopped after generation {search.generation}; checkpoint written. Resume with:\n"
              f"  python training/moea_ffnn.py --resume {out}", file=sys.stderr)
        raise KeyboardInterrupt
    search_wall = wall_before + time.perf_counter() - t_run
    _finish(out, cfg, search, train_tasks, heldout, search_wall, time.perf_counter() - started)
    return out


def _write_config(out: Path, cfg: TrainConfig, search: IslandSearch, status: str, extra: dict | None = None) -> None:
    p = search.problem
    d = {
        "config": asdict(cfg),
        "arch": asdict(p.arch),
        "spec": p.spec.to_dict(),
        "objective": p.cfg.to_dict(),
        "hv_normalisation": {"scale": HV_SCALE.tolist(), "ref_point": HV_REF.tolist()},
        "n_params": p.arch.n_params,
        "status": status,
        "machine": {"python": platform.python_version(), "platform": platform.platform()},
    }
    d.update(extra or {})
    dump_json(out / "config.json", d)


def _write_history(out: Path, history: list[dict]) -> None:
    if history:
        _write_csv(out / "history.csv", list(history[0]), history)


def _write_csv(path: Path, columns: list[str], rows: list[dict]) -> None:
    """Atomically write ``rows`` (keys beyond ``columns`` are dropped)."""
    tmp = Path(str(path) + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)


def _finish(out: Path, cfg: TrainConfig, search: IslandSearch, train_tasks, heldout, search_wall: float, total_wall: float) -> None:
    p = search.problem
    arc = search.archive
    t0 = time.perf_counter()
    # Report exact (float64) objectives: the search ranked on the float32 fast path.
    if len(arc.X):
        ev = evaluate_population(arc.X, train_tasks, p.arch, p.spec, p.cfg, p.max_steps, dtype=np.float64)
        idx = np.flatnonzero(ev.constraint <= 0)
        idx = np.sort(idx[non_dominated(ev.objectives[idx])])
        X, F, success = arc.X[idx], ev.objectives[idx], ev.success[idx]
        island, generation = arc.island[idx], arc.generation[idx]
    else:
        X = np.zeros((0, p.n_var))
        F = np.zeros((0, 3))
        success = np.zeros((0, len(train_tasks)), bool)
        island = generation = np.zeros(0, int)
    if len(X):
        heldout_rate = evaluate_population(X, heldout, p.arch, p.spec, p.cfg, p.max_steps, dtype=np.float64).success_rate
    else:
        heldout_rate = np.zeros(0)
    ids = [f"c{i:04d}" for i in range(len(X))]
    ctrl_dir = out / "controllers"
    ctrl_dir.mkdir(exist_ok=True)
    for old in ctrl_dir.glob("*.safetensors"):
        old.unlink()
    rows = []
    for i, cid in enumerate(ids):
        obj = dict(zip(core.OBJECTIVE_NAMES, map(float, F[i])))
        meta = dict(obj, id=cid, run=str(out), island=int(island[i]), generation=int(generation[i]),
                    train_success=float(success[i].mean()), heldout_success=float(heldout_rate[i]), seed=cfg.seed)
        save_controller(ctrl_dir / f"{cid}.safetensors", FFNN.from_flat(X[i], p.arch), p.spec, **meta)
        rows.append({"id": cid, **{k: repr(v) for k, v in obj.items()}, "train_success": f"{success[i].mean():.6g}",
                     "heldout_success": f"{heldout_rate[i]:.6g}", "island": int(island[i]), "generation": int(generation[i])})
    _write_csv(out / "front.csv", FRONT_COLUMNS, rows)
    selected = {}
    if len(F):
        for name, prof in load_profiles().items():
            j = select_index(F, prof)
            selected[name] = {"id": ids[j], **dict(zip(core.OBJECTIVE_NAMES, map(float, F[j]))),
                              "heldout_success": float(heldout_rate[j]), "method": prof["method"], "weights": prof["weights"]}
    dump_json(out / "selected.json", selected)
    report_s = time.perf_counter() - t0
    extra = {"wall_clock_s": round(search_wall, 3), "env_steps": int(p.steps), "evaluations": search.evaluations,
             "eval_seconds": round(search.eval_seconds, 3), "algo_seconds": round(search.algo_seconds, 3),
             "report_seconds": round(report_s, 3), "migrations": search.migrations}
    _write_config(out, cfg, search, status="finished", extra=extra)
    _write_history(out, search.history)
    t1 = time.perf_counter()
    try:
        if cfg.figures:
            write_figures(out, update_summary=False)  # figures/ first: the summary embeds them
    except Exception as exc:  # noqa: BLE001 - a figure must never cost a finished run
        print(f"warning: figures not written: {exc}", file=sys.stderr)
    extra["figure_seconds"] = round(time.perf_counter() - t1, 3)
    _write_summary(out, cfg, search, F, ids, success, heldout_rate, selected, extra, heldout)


def _paper_claims(controller_path: Path, spec: ArmSpec, ocfg: core.ObjectiveConfig, max_steps: int) -> list[str]:
    net = load_controller(controller_path)
    lines = ["| task | reached | steps | path length (m) | straight line (m) | f_distance (m) | f_stability (m/s) |",
             "|---|---|---|---|---|---|---|"]
    for name in ("P1", "P2"):
        task = paper_task(name, spec)
        ev, q, hand = rollout(net, task, spec, ocfg, max_steps)
        path = float(np.linalg.norm(np.diff(hand, axis=0), axis=1).sum())
        straight = float(np.linalg.norm(np.asarray(task.goal) - hand[0]))
        lines.append(f"| {name} | {'yes' if ev.success[0, 0] else 'no'} | {int(ev.per_task[0, 0, 0])} | {path:.3f} | "
                     f"{straight:.3f} | {ev.per_task[0, 0, 1]:.4f} | {ev.per_task[0, 0, 2]:.3f} |")
    return lines


def _write_summary(out, cfg, search, F, ids, success, heldout_rate, selected, extra, heldout) -> None:
    p = search.problem
    s = search.settings
    L = [f"# Run `{out.name}`", "",
         f"Multi-population NSGA-II (pymoo), islands {list(s.islands)} with strategies {list(s.strategies)}, "
         f"{search.generation} generations" + (f" (wall-clock budget {cfg.budget_minutes} min)" if cfg.budget_minutes else "")
         + f", ring migration every {s.migration_interval} generations ({s.migration_count} individuals), "
         f"seed {cfg.seed}. Controller: FFNN {p.arch.n_inputs}-{p.arch.hidden}-3 tanh, obs mode `{p.arch.obs_mode}`, "
         f"{p.arch.n_params} weights in [-{cfg.weight_bound}, {cfg.weight_bound}]. "
         f"{len(p.tasks)} training tasks (P1 + sampled), {len(heldout)} held-out tasks.", "",
         "## Time", "",
         f"- search wall clock: {extra['wall_clock_s']:.1f} s "
         f"(evaluation {extra['eval_seconds']:.1f} s, algorithm {extra['algo_seconds']:.1f} s); "
         f"report (float64 re-evaluation, held-out tests, files): {extra['report_seconds']:.1f} s, "
         f"figures: {extra.get('figure_seconds', 0):.1f} s",
         f"- {extra['evaluations']} controller evaluations, {extra['env_steps']:,} arm-steps simulated "
         f"({extra['env_steps'] / max(extra['eval_seconds'], 1e-9) / 1e6:.1f} M arm-steps/s in evaluation)",
         f"- final hypervolume {search.history[-1]['hypervolume']:.4f} (scale {HV_SCALE.tolist()}, ref {HV_REF.tolist()}), "
         f"{search.migrations} migrations", "",
         "## Selected controllers", "",
         "| profile | id | f_time | f_distance | f_stability | held-out success |", "|---|---|---|---|---|---|"]
    for name, sel in selected.items():
        L.append(f"| {name} | {sel['id']} | {sel['f_time']:.1f} | {sel['f_distance']:.4f} | {sel['f_stability']:.3f} | {sel['heldout_success']:.1%} |")
    if "balanced" in selected:
        L += ["", "## The paper's claim: one controller for P1 and P2", "",
              f"Balanced controller `{selected['balanced']['id']}` (P2 moves P1's goal 10 cm in x; P2 is not a training task):", ""]
        L += _paper_claims(out / "controllers" / f"{selected['balanced']['id']}.safetensors", p.spec, p.cfg,
                           p.max_steps)
    L += ["", f"## Front ({len(F)} controllers)", "",
          "| id | f_time | f_distance | f_stability | train success | held-out success |", "|---|---|---|---|---|---|"]
    order = np.argsort(F[:, 0]) if len(F) else []
    for i in order:
        L.append(f"| {ids[i]} | {F[i, 0]:.1f} | {F[i, 1]:.4f} | {F[i, 2]:.3f} | {success[i].mean():.0%} | {heldout_rate[i]:.1%} |")
    L += figures_section(out)
    (out / "summary.md").write_text("\n".join(L) + "\n")


def select(run_dir: str, profile: str, out: str | None = None, profiles_file: str | None = None) -> dict:
    """Pick the controller of a finished run for ``profile``; optionally copy its file to ``out``."""
    import shutil

    run = Path(run_dir)
    if not (run / "front.csv").is_file():
        raise FileNotFoundError(f"{run}: no front.csv (is this a finished run directory?)")
    profiles = load_profiles(profiles_file)
    if profile not in profiles:
        raise ValueError(f"unknown profile {profile!r}; known: {sorted(profiles)}")
    with open(run / "front.csv") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{run}: the front is empty (no controller reached every training goal)")
    F = np.array([[float(r[k]) for k in core.OBJECTIVE_NAMES] for r in rows])
    row = rows[select_index(F, profiles[profile])]
    src = run / "controllers" / f"{row['id']}.safetensors"
    result = {"profile": profile, **row, "path": str(src)}
    if out:
        dst = Path(out)
        if dst.suffix != ".safetensors":
            dst = dst.with_suffix(".safetensors")
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, dst)
        result["written"] = str(dst)
    return result
