"""A seed sweep: one training run per seed (``OUT/seed<N>/``, a full run directory each).

A finished run is kept and reused, an interrupted one resumed, so a sweep that stopped continues
where it was. The table and the figure over the seeds are [`assistive_arm_gym.report.sweep`][]'s.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

from assistive_arm_gym.moea.ray_backend import IslandLost, node_cpus, require_ray, start_ray, stop_ray_in_background
from assistive_arm_gym.moea.run import train
from assistive_arm_gym.moea.train_config import TrainConfig, parse_train_config
from assistive_arm_gym.rundir.contents import read_config
from assistive_arm_gym.rundir.files import RunError, write_json

__all__ = ["SWEEP_RETRIES", "sweep_configs", "run_sweep"]

SWEEP_RETRIES = 3
"""How many times a seed's run lost on Ray (its worker or node died) is started again, from its checkpoint."""


def sweep_configs(seeds: list[int], preset: str, out: Path, quick: bool, extra: list[str]) -> list[TrainConfig]:
    """Every seed's TrainConfig (``extra``: training flags for every run), validated before any run starts."""
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds repeats a seed: {seeds}")
    for flag in ("--seed", "--out", "--resume", "--backend", "--ray-address"):
        if any(a == flag or a.startswith(flag + "=") for a in extra):
            raise ValueError(f"{flag} is the sweep's to set, not a flag for its runs")
    base = ["--preset", preset, *(["--quick"] if quick else []), *extra]
    return [parse_train_config([*base, "--seed", str(s), "--out", str(out / f"seed{s}"), "--no-progress"]) for s in seeds]


def _state(run: Path) -> str:
    if (run / "front.csv").is_file() and read_config(run).get("status") == "finished":
        return "finished"
    return "interrupted" if (run / "checkpoint.pkl").is_file() else "new"


def _one(cfg: TrainConfig) -> str:
    """Train (or resume) one seed's run; returns its directory."""
    state = _state(Path(cfg.out))
    if state == "finished":
        return cfg.out
    if state == "interrupted":
        cfg = replace(TrainConfig(), resume=cfg.out, progress=False, figures=cfg.figures, workers=cfg.workers)
    train(cfg)
    return cfg.resume or cfg.out


def _one_on_ray(cfg: TrainConfig) -> tuple[str, str, str]:
    """`_one` in a Ray task: its directory, and the node id and address it ran on."""
    import ray

    return _one(cfg), ray.get_runtime_context().get_node_id(), ray.util.get_node_ip_address()


def run_sweep(
    cfgs: list[TrainConfig], backend: str = "local", ray_address: str | None = None, progress: bool = True
) -> list[str]:
    """Every run, one after the other (each with the machine's cores as workers) or as Ray tasks (one CPU each,
    spread over the cluster's nodes; ``OUT/ray_runs.json`` says which seed ran on which node)."""
    if backend == "local":
        done = []
        for i, cfg in enumerate(cfgs):
            if progress:
                print(f"[{i + 1}/{len(cfgs)}] seed {cfg.seed}: {_state(Path(cfg.out))} -> {cfg.out}", file=sys.stderr, flush=True)
            done.append(_one(cfg))
        return done
    own = not require_ray().is_initialized()  # ValueError with the install command if Ray is missing
    ray = start_ray(ray_address)
    cpus = list(node_cpus().values())
    if max(cpus, default=0.0) < 1:  # a task of one CPU would wait for good
        raise ValueError(f"a sweep's runs are Ray tasks of 1 CPU each; no node of the cluster has one (nodes' CPUs: {cpus})")
    task = ray.remote(num_cpus=1, max_retries=0, scheduling_strategy="SPREAD")(_one_on_ray)
    refs = {task.remote(replace(cfg, workers=1)): cfg for cfg in cfgs}
    done, where, lost = [], {}, {cfg.out: 0 for cfg in cfgs}
    pending = list(refs)
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        cfg = refs.pop(ready[0])
        try:
            run, node, ip = ray.get(ready[0])
        except ray.exceptions.RayTaskError as exc:  # the run itself raised
            raise RunError(f"the run of seed {cfg.seed} failed: {exc.cause if exc.cause is not None else exc}") from None
        except ray.exceptions.RayError as exc:  # its worker or node died: it goes on from its checkpoint
            lost[cfg.out] += 1
            if lost[cfg.out] > SWEEP_RETRIES:
                raise IslandLost(
                    f"the run of seed {cfg.seed} was lost on Ray {lost[cfg.out]} times ({type(exc).__name__}); finished runs "
                    "are kept and interrupted ones resume from their checkpoints: run the same command again"
                ) from None
            print(
                f"the run of seed {cfg.seed} was lost on Ray ({type(exc).__name__}): it goes on from its last checkpoint "
                f"(retry {lost[cfg.out]} of {SWEEP_RETRIES})",
                file=sys.stderr,
                flush=True,
            )
            again = task.remote(replace(cfg, workers=1))
            refs[again] = cfg
            pending.append(again)
            continue
        done.append(run)
        where[str(cfg.seed)] = {"node": node, "node_ip": ip}
        write_json(Path(run).parent / "ray_runs.json", dict(sorted(where.items(), key=lambda kv: int(kv[0]))))
        if progress:
            print(f"[{len(done)}/{len(cfgs)}] seed {cfg.seed} finished on node {node[:8]} at {ip}", file=sys.stderr, flush=True)
    if own:  # while the caller summarises the sweep
        stop_ray_in_background()
    return sorted(done, key=[c.out for c in cfgs].index)
