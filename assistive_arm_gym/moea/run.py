"""A training run of the multi-population NSGA-II, start to finish: the run directory, the
generation loop with progress and checkpoints, resuming, and the final float64 report
(front, controllers, profile picks, summary). Its settings are [`train_config`][]'s.

    python training/moea_ffnn.py                        # the paper preset (Table 2)
    python training/moea_ffnn.py --quick --out runs/q   # tiny, for a smoke test
    python training/moea_ffnn.py --resume runs/paper    # continue a stopped run
    python training/moea_ffnn.py --backend ray          # each island a Ray actor ([distributed] extra)
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from assistive_arm_gym.evaluation.indicators import HV_REF, hv_scale, non_dominated, wilson_interval
from assistive_arm_gym.evaluation.paper_check import check_paper_tasks
from assistive_arm_gym.evaluation.planning import has_ompl, scene_reference_family
from assistive_arm_gym.evaluation.profiles import load_profiles, validated_pick
from assistive_arm_gym.evaluation.reference import reference_family
from assistive_arm_gym.moea.islands import IslandSearch
from assistive_arm_gym.moea.problem import ControllerProblem
from assistive_arm_gym.moea.ray_backend import (
    IslandLost,
    RayIslands,
    head_is_up,
    require_ray,
    start_ray,
    stop_ray_in_background,
    wait_ray_stopped,
)
from assistive_arm_gym.moea.train_config import TrainConfig, run_fingerprint
from assistive_arm_gym.policies.network import FFNNArch, read_controller, write_controller
from assistive_arm_gym.report.files import write_figures
from assistive_arm_gym.report.summary import ray_placement, write_summary
from assistive_arm_gym.rundir.columns import MOEA_FRONT_COLUMNS, RUN_OUTPUTS
from assistive_arm_gym.rundir.contents import (
    clear_run_outputs,
    read_config,
    read_tasks,
    read_validation_tasks,
    write_heldout,
    write_reference,
    write_tasks,
)
from assistive_arm_gym.rundir.files import RunError, read_json, write_csv, write_json
from assistive_arm_gym.rundir.lock import lock_run_dir
from assistive_arm_gym.sim.arm import ArmSpec
from assistive_arm_gym.sim.objectives import OBJECTIVE_NAMES, ObjectiveConfig
from assistive_arm_gym.sim.scene import Scene
from assistive_arm_gym.sim.tasks import make_run_tasks, make_validation_tasks, straight_line_collides
from assistive_arm_gym.util.machine import machine_info
from assistive_arm_gym.util.output_file import check_output_dir
from assistive_arm_gym.util.signals import StopSignals

__all__ = ["new_search", "train"]


def _dir_fingerprint(out: Path, config: dict) -> str:
    """[`run_fingerprint`][] of ``config`` and the run directory's ``tasks.json`` as written."""
    return run_fingerprint(config, read_json(out / "tasks.json"))


def _bar(total: int, initial: int, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, unit="gen", disable=not enabled, dynamic_ncols=True, file=sys.stderr)


def train(cfg: TrainConfig) -> Path:
    """Run (or, with ``cfg.resume``, resume) a search and write the run directory; returns its path.

    Exits with a checkpoint on Ctrl-C/SIGTERM (raises ``KeyboardInterrupt`` afterwards).
    """
    inputs = {"arm file": cfg.arm, "scene file": cfg.scene}
    check_output_dir(cfg.resume or cfg.out, "--resume" if cfg.resume else "--out", inputs, ("config.json", *RUN_OUTPUTS))
    if cfg.arm and not cfg.resume:
        ArmSpec.from_file(cfg.arm)  # a bad arm file is refused before anything (the lock included) is written
    if cfg.scene and not cfg.resume:
        Scene.from_file(cfg.scene)  # so is a bad scene file
    with lock_run_dir(cfg.resume or cfg.out):
        return _train(cfg)


def _train(cfg: TrainConfig) -> Path:
    if cfg.backend == "ray":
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
        spec = ArmSpec.from_file(cfg.arm) if cfg.arm else ArmSpec()
        scene = Scene.from_file(cfg.scene) if cfg.scene else None
        if (out / "front.csv").exists() and not cfg.overwrite:
            raise FileExistsError(f"{out} already holds a finished run; pass --overwrite or choose another --out")
        if (out / "checkpoint.pkl").exists() and not cfg.overwrite:
            raise FileExistsError(
                f"{out} holds an interrupted run (checkpoint.pkl); continue it with --resume {out}, "
                "or pass --overwrite to start afresh"
            )
        out.mkdir(parents=True, exist_ok=True)
        _mark_overwritten(out)
        clear_run_outputs(out)
        train_tasks, heldout = make_run_tasks(
            cfg.seed,
            cfg.train_tasks,
            cfg.heldout_tasks,
            cfg.heldout_seed,
            spec,
            cover=cfg.cover_tasks,
            scene=scene,
            line_collides_share=cfg.line_collides_share,
        )
        search = new_search(cfg, train_tasks, spec, scene)
        wall_before = 0.0
        validation = make_validation_tasks(cfg.validation_tasks, cfg.validation_seed, spec, scene, cfg.line_collides_share)
        write_tasks(out, train_tasks, heldout, validation)
        _write_config(out, cfg, search, status="running")
        search.fingerprint = _dir_fingerprint(out, read_config(out)["config"])

    search.problem.workers = cfg.workers or (os.cpu_count() or 1)  # not part of what a run computes: this session's
    search.problem.start_workers()  # fork before Ray (or anything else) starts threads
    try:
        if cfg.backend == "ray":
            search, search_wall = _on_ray(out, cfg, search, wall_before)
        else:
            search_wall = _loop(out, cfg, search, wall_before)
        _finish(out, cfg, search, heldout, search_wall)
        return out
    finally:
        search.backend.close()
        search.problem.close()
        wait_ray_stopped()


RAY_RETRIES = 3
"""How many times a Ray run that lost island actors (their process or node died) goes back to its last
checkpoint and goes on with the nodes left, before it stops for ``--resume``."""


def _on_ray(out: Path, cfg: TrainConfig, search: IslandSearch, wall_before: float) -> tuple[IslandSearch, float]:
    """`_loop` with one Ray actor per island: the search and its wall clock. An island lost mid-run (its process
    or its node died) sends the search back to its last checkpoint, with new actors on the nodes left: the same
    search from there, so the same front. After `RAY_RETRIES` losses the run stops for ``--resume``. A Ray
    runtime this run started (or connected to) is stopped once the search is over, while the report is made."""
    own = not require_ray().is_initialized()
    for attempt in range(RAY_RETRIES + 1):
        try:
            _start_ray_backend(out, cfg, search)
            search_wall = _loop(out, cfg, search, wall_before)
            search.backend.sync()  # the islands as the actors left them; from here on the run needs no Ray
            search.backend.close()
            search.use_backend(None)
            if own:
                stop_ray_in_background()
            return search, search_wall
        except IslandLost as exc:
            if not head_is_up():  # nothing more to ask of this cluster (even stopping the actors would wait 60 s)
                search.backend.actors = []
                raise IslandLost(
                    f"the Ray cluster's head is gone ({exc.lost or exc}, generation {exc.generation or search.generation + 1}); "
                    f"the last checkpoint is intact: continue with assistive-arm train --resume {out}, on a cluster that is "
                    "up again or with --backend local"
                ) from None
            if attempt == RAY_RETRIES:
                if exc.checkpoint is None:  # lost while placing the actors: the checkpoint is the one they started from
                    raise IslandLost(f"{exc}; continue with assistive-arm train --resume {out}") from None
                raise
            lost_in = exc.generation or search.generation + 1
            search.backend.close()
            search = _back_to(out / "checkpoint.pkl", search)  # on Ray there is always one: written before the actors
            wall_before = float(search.history[-1].get("wall_s", 0.0)) if search.history else 0.0
            print(
                f"{exc.lost or exc} during generation {lost_in}: generations {search.generation + 1}-{lost_in} are "
                f"redone from the checkpoint of generation {search.generation} on the nodes left "
                f"(retry {attempt + 1} of {RAY_RETRIES})",
                file=sys.stderr,
                flush=True,
            )
        finally:
            search.backend.close()
    raise AssertionError("unreachable")


def _back_to(path: Path, search: IslandSearch) -> IslandSearch:
    """The search as its checkpoint ``path`` holds it, on ``search``'s problem (its workers, this session's)."""
    back = IslandSearch.load(path)
    problem = search.problem
    problem.steps = back.problem.steps
    back.problem = problem
    for alg in back.islands:
        alg.problem = problem
    back.fingerprint = getattr(search, "fingerprint", None)
    return back


def new_search(cfg: TrainConfig, train_tasks: list, spec: ArmSpec, scene: Scene | None) -> IslandSearch:
    """The search ``cfg`` starts from (its controller, objectives and islands) on ``train_tasks``, evaluated in
    this process until [`start_workers`][ControllerProblem.start_workers]."""
    arch = FFNNArch(obs_mode=cfg.obs_mode, hidden=cfg.hidden, action_mode=cfg.action_mode)
    objective = ObjectiveConfig(stability=cfg.stability)
    problem = ControllerProblem(
        train_tasks, arch, spec, objective, cfg.weight_bound, cfg.max_steps, scene=scene, misses=cfg.train_misses
    )
    return IslandSearch(problem, cfg.search, seed=cfg.seed, engine=cfg.engine)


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
    if not (out / "checkpoint.pkl").exists():  # a lost actor must leave something to resume from
        search.save(out / "checkpoint.pkl")
    ray = start_ray(cfg.ray_address, None if cfg.ray_address else (cfg.workers or None))
    backend = RayIslands(search, cfg.ray_shards)
    search.use_backend(backend)
    print(f"Ray: {ray_placement(backend.nodes, backend.node_ips, backend.cpus)}", file=sys.stderr, flush=True)
    write_json(
        out / "ray_actors.json",
        {
            "address": ray.get_runtime_context().gcs_address,
            "cluster_cpus": ray.cluster_resources().get("CPU"),
            "actor_cpus": backend.cpus,
            "pids": backend.pids,
            "nodes": backend.nodes,
            "node_ips": backend.node_ips,
        },
    )


def _loop(out: Path, cfg: TrainConfig, search: IslandSearch, wall_before: float) -> float:
    """The generations left, with checkpoints, stops and the progress bar; the search's wall clock in all."""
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
            f"  assistive-arm train --resume {out}",
            file=sys.stderr,
        )
        raise KeyboardInterrupt
    return wall_before + time.perf_counter() - t_run


@contextlib.contextmanager
def _lost_islands(out: Path, search: IslandSearch, checkpointed):
    """Turn a lost Ray actor into an [`IslandLost`][] that says what is left to resume from."""
    try:
        yield
    except Exception as exc:
        if not isinstance(exc, IslandLost):
            raise
        gen = checkpointed()
        left = (
            f"the last checkpoint (generation {gen}) is intact: continue with assistive-arm train --resume {out}"
            if gen is not None
            else "no checkpoint was written; start the run again"
        )
        lost = IslandLost(f"{exc} during generation {search.generation + 1}; {left}")
        lost.lost, lost.generation, lost.checkpoint = str(exc), search.generation + 1, gen
        raise lost from None


def _write_config(out: Path, cfg: TrainConfig, search: IslandSearch, status: str, extra: dict | None = None) -> None:
    p = search.problem
    scene = getattr(p, "scene", None)
    d = {
        "kind": "moea",
        "config": cfg.to_dict(),
        "arch": asdict(p.arch),
        "spec": p.spec.to_dict(),
        **({"scene": scene.to_dict()} if scene is not None else {}),
        "objective": p.cfg.to_dict(),
        "hv_normalisation": {"scale": hv_scale(p.spec).tolist(), "ref_point": HV_REF.tolist()},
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
    validation = read_validation_tasks(out) or make_validation_tasks(
        cfg.validation_tasks, cfg.validation_seed, p.spec, p.scene, cfg.line_collides_share
    )
    val = p.evaluation(X, validation, dtype=np.float64) if len(X) else None
    if len(X):
        held = p.evaluation(X, heldout, dtype=np.float64)
    heldout_rate = held.success_rate if held is not None else np.zeros(0)
    val_rate = val.success_rate if val is not None else np.zeros(0)
    val_low, val_high = wilson_interval(val.success.sum(axis=1), len(validation)) if val is not None else ((), ())
    ids = [f"c{i:04d}" for i in range(len(X))]
    _write_controllers(out, cfg, p, X, ids, F, success, heldout_rate, island, generation)
    rows = [
        {
            "id": cid,
            **{k: repr(float(v)) for k, v in zip(OBJECTIVE_NAMES, F[i])},
            "train_success": f"{success[i].mean():.6g}",
            "validation_success": f"{val_rate[i]:.6g}",
            "validation_low": f"{val_low[i]:.6g}",
            "validation_high": f"{val_high[i]:.6g}",
            "heldout_success": f"{heldout_rate[i]:.6g}",
            "island": int(island[i]),
            "generation": int(generation[i]),
        }
        for i, cid in enumerate(ids)
    ]
    write_csv(out / "front.csv", MOEA_FRONT_COLUMNS, rows)
    # In a scene, the held-out tasks whose straight line collides, reported apart: the ones a scene makes hard.
    hard = straight_line_collides(heldout, p.spec, p.scene) if p.scene is not None and held is not None else None
    selected = {}
    for name, prof in load_profiles().items() if len(F) else ():
        j, validated = validated_pick(F, val_rate, prof, cfg.min_validation_success)
        selected[name] = {
            "id": ids[j],
            **dict(zip(OBJECTIVE_NAMES, map(float, F[j]))),
            "validation_success": float(val_rate[j]),
            "validated": validated,
            "heldout_success": float(heldout_rate[j]),
            **(
                {"heldout_line_collides": int(hard.sum()), "heldout_success_line_collides": float(held.success[j, hard].mean())}
                if hard is not None and hard.any() and held is not None
                else {}
            ),
            "method": prof["method"],
            "weights": prof["weights"],
            "paper_tasks": check_paper_tasks(
                read_controller(out / "controllers" / f"{ids[j]}.safetensors"), p.spec, p.cfg, p.max_steps
            ),
        }
    write_json(out / "selected.json", selected)
    write_heldout(out, ids, held)
    if p.scene is not None and has_ompl():  # in a scene the reference must go around the boxes too
        if cfg.progress:
            print(f"planning the collision-aware reference (OMPL) for the {len(heldout)} held-out tasks ...", flush=True)
        family = scene_reference_family(heldout, p.scene, p.spec, p.cfg, p.max_steps)
    else:
        family = reference_family(heldout, spec=p.spec, cfg=p.cfg, max_steps=p.max_steps, scene=p.scene)
    write_reference(out, family)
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
    if cfg.backend == "ray" and (out / "ray_actors.json").is_file():
        actors = read_json(out / "ray_actors.json")
        extra["ray"] = {k: actors.get(k) for k in ("actor_cpus", "nodes", "node_ips")}
    _write_config(out, cfg, search, status="finished", extra=extra)
    _write_history(out, search.history)
    t1 = time.perf_counter()
    if cfg.figures:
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
    try:
        for i, cid in enumerate(ids):
            meta = dict(
                zip(OBJECTIVE_NAMES, map(float, F[i])),
                id=cid,
                run=str(out),
                island=int(island[i]),
                generation=int(generation[i]),
                train_success=float(success[i].mean()),
                heldout_success=float(heldout_rate[i]),
                seed=cfg.seed,
            )
            write_controller(fresh / f"{cid}.safetensors", X[i], p.arch, p.spec, **meta)
    except BaseException:  # a full disk: the old controllers/ stays as it was, the half-written copy goes
        shutil.rmtree(fresh, ignore_errors=True)
        raise
    old = out / "controllers"
    if old.exists():
        stale = out / "controllers.old"
        shutil.rmtree(stale, ignore_errors=True)
        os.replace(old, stale)
        os.replace(fresh, old)
        shutil.rmtree(stale, ignore_errors=True)
    else:
        os.replace(fresh, old)
