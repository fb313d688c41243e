"""A seed sweep: one training run per seed, then one table and one figure over the seeds.

    python training/sweep.py --seeds 0 1 2 3 --preset best                 # one run after the other
    python training/sweep.py --seeds 0 1 2 3 --preset best --backend ray   # the runs as Ray tasks
    python training/sweep.py --seeds 0 1 --quick --out runs/sweep_q        # tiny, for a smoke test

Any other flag goes to every run (``--generations 100``, ``--train-tasks 32``, ...). Each seed's run
is ``OUT/seed<N>/`` (a full run directory). A finished run is kept and reused, an interrupted one
resumed, so a sweep that stopped continues where it was. Writes ``OUT/sweep.md`` (mean ± sd and
per-seed hypervolume, front size and held-out success of each profile pick) and
``OUT/figures/hypervolume.png`` (hypervolume against evaluations, mean and a band over seeds).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..indicators import hypervolume
from ..runs import RunError, read_config, read_csv, read_json, write_json, write_text
from .run import BACKENDS, TrainConfig, parse_train_config, train

__all__ = ["sweep_configs", "run_sweep", "summarise_sweep", "main"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="sweep.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter, allow_abbrev=False
    )
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3], help="one training run per seed (default: 0 1 2 3)")
    p.add_argument("--preset", default="best", help="the runs' preset (default: best)")
    p.add_argument("--out", default="runs/sweep", help="sweep directory: OUT/seed<N>/ per run, OUT/sweep.md")
    p.add_argument("--backend", default="local", choices=BACKENDS, help="'local': one run after the other; 'ray': Ray tasks")
    p.add_argument("--ray-address", default=None, help="with --backend ray: a running cluster ('auto' or HEAD:6379)")
    p.add_argument("--quick", action="store_true", help="tiny runs (training's --quick)")
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress output")
    return p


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


def run_sweep(
    cfgs: list[TrainConfig], backend: str = "local", ray_address: str | None = None, progress: bool = True
) -> list[str]:
    """Every run, one after the other (each with the machine's cores as workers) or as Ray tasks (one CPU each)."""
    if backend == "local":
        done = []
        for i, cfg in enumerate(cfgs):
            if progress:
                print(f"[{i + 1}/{len(cfgs)}] seed {cfg.seed}: {_state(Path(cfg.out))} -> {cfg.out}", file=sys.stderr, flush=True)
            done.append(_one(cfg))
        return done
    from .ray_backend import IslandLost, start_ray

    ray = start_ray(ray_address)  # ValueError with the install command if Ray is missing
    task = ray.remote(num_cpus=1, max_retries=0)(_one)
    refs = {task.remote(replace(cfg, workers=1)): cfg for cfg in cfgs}
    done = []
    pending = list(refs)
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        seed = refs[ready[0]].seed
        try:
            done.append(ray.get(ready[0]))
        except ray.exceptions.RayTaskError as exc:  # the run itself raised
            raise RunError(f"the run of seed {seed} failed: {exc.cause if exc.cause is not None else exc}") from None
        except ray.exceptions.RayError as exc:  # its worker or node died
            raise IslandLost(
                f"the run of seed {seed} was lost on Ray ({type(exc).__name__}); finished runs are kept and interrupted "
                "ones resume from their checkpoints: run the same command again"
            ) from None
        if progress:
            print(f"[{len(done)}/{len(cfgs)}] seed {refs[ready[0]].seed} finished", file=sys.stderr, flush=True)
    return sorted(done, key=[c.out for c in cfgs].index)


def _ms(v) -> str:
    v = np.asarray(v, dtype=float)
    return f"{v.mean():.4g} ± {v.std(ddof=1):.2g}" if len(v) > 1 else f"{v[0]:.4g}"


def summarise_sweep(out: Path, runs: list[str]) -> Path:
    """``sweep.md`` and ``figures/hypervolume.png`` over the finished runs ``runs``."""
    rows = []
    curves = []
    for run in map(Path, runs):
        cfg = read_config(run)
        front = read_csv(run / "front.csv")
        F = np.array([[float(r[k]) for k in ("f_time", "f_distance", "f_stability")] for r in front]).reshape(-1, 3)
        hvn = cfg.get("hv_normalisation") or {}
        kw = {"scale": np.asarray(hvn["scale"]), "ref_point": np.asarray(hvn["ref_point"])} if hvn else {}
        selected = read_json(run / "selected.json") if (run / "selected.json").is_file() else {}
        rows.append(
            {
                "seed": cfg["config"]["seed"],
                "hv": hypervolume(F, **kw) if len(F) else 0.0,
                "front": len(F),
                "wall": float(cfg.get("wall_clock_s") or np.nan),
                "picks": {name: float(s["heldout_success"]) for name, s in selected.items()},
            }
        )
        hist = read_csv(run / "history.csv")
        curves.append((np.array([float(h["evaluations"]) for h in hist]), np.array([float(h["hypervolume"]) for h in hist])))
    profiles = list(dict.fromkeys(p for r in rows for p in r["picks"]))
    c0 = read_config(Path(runs[0]))["config"]
    lines = [
        f"# Seed sweep `{out.name}`",
        "",
        f"Preset `{c0['preset']}`{' (--quick)' if c0.get('quick') else ''}, islands {c0['search']['islands']}, "
        f"{c0['search']['generations']} generations"
        + (f" + CMA-ES end push {c0['search']['push_ends']}" if any(c0["search"].get("push_ends", ())) else "")
        + f", {len(rows)} seeds. Hypervolume: the final front (float64 objectives "
        "on the training tasks) under the run's `hv_normalisation`; held-out success of each profile's pick "
        "(`selected.json`).",
        "",
        "| | hypervolume | front size | wall clock (s) | " + " | ".join(f"{p} held-out" for p in profiles) + " |",
        "|---|---|---|---|" + "---|" * len(profiles),
        f"| mean ± sd | {_ms([r['hv'] for r in rows])} | {_ms([r['front'] for r in rows])} | {_ms([r['wall'] for r in rows])} | "
        + " | ".join(_ms([r["picks"].get(p, np.nan) * 100 for r in rows]) + " %" for p in profiles)
        + " |",
    ]
    for r in rows:
        lines.append(
            f"| seed {r['seed']} | {r['hv']:.4f} | {r['front']} | {r['wall']:.1f} | "
            + " | ".join(f"{r['picks'].get(p, np.nan):.1%}" for p in profiles)
            + " |"
        )
    figure = _plot(out / "figures" / "hypervolume.png", curves, [r["seed"] for r in rows])
    lines += ["", f"![hypervolume against evaluations]({figure.relative_to(out)})", ""]
    write_json(out / "sweep.json", {"runs": [str(r) for r in runs], "rows": rows})
    return write_text(out / "sweep.md", "\n".join(lines))


def _plot(path: Path, curves, seeds) -> Path:
    from ..report.figures import new_figure, save_figure

    fig = new_figure(7.0, 4.2)
    ax = fig.subplots()
    grid = np.linspace(0, min(c[0][-1] for c in curves), 200)
    Y = np.array([np.interp(grid, x, y, left=0.0) for x, y in curves])
    for (x, y), s in zip(curves, seeds):
        ax.plot(x, y, color="0.6", lw=0.8, alpha=0.7, label="each seed" if s == seeds[0] else None)
    ax.plot(grid, Y.mean(axis=0), "C0-", lw=2, label=f"mean over {len(curves)} seeds")
    if len(curves) > 1:
        sd = Y.std(axis=0, ddof=1)
        lo, hi = np.clip(Y.mean(axis=0) - sd, 0, 1), np.clip(Y.mean(axis=0) + sd, 0, 1)  # a hypervolume lies in [0, 1]
        ax.fill_between(grid, lo, hi, color="C0", alpha=0.25, label="± 1 sd")
    ax.set_xlabel("evaluations")
    ax.set_ylabel("archive hypervolume (training tasks)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    """``sweep.py`` / ``assistive-arm sweep``: exit 0 written, 2 bad input or a failed run, 3 a run lost on Ray."""
    from .ray_backend import IslandLost

    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args, extra = _parser().parse_known_args(argv)
        if args.ray_address and args.backend != "ray":
            raise ValueError("--ray-address needs --backend ray")
        out = Path(args.out)
        cfgs = sweep_configs(args.seeds, args.preset, out, args.quick, extra)
        out.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        runs = run_sweep(cfgs, args.backend, args.ray_address, args.progress)
        md = summarise_sweep(out, runs)
    except IslandLost as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 3
    except (RunError, ValueError, FileExistsError, FileNotFoundError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(
        f"{md} written ({len(runs)} runs, {time.perf_counter() - t0:.1f} s, backend {args.backend}, {os.cpu_count()} CPUs here)"
    )
    return 0
