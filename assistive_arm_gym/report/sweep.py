"""``sweep.md`` and ``figures/hypervolume.png`` over the runs of a seed sweep (:mod:`assistive_arm_gym.moea.sweep`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..indicators import hypervolume
from ..runs import read_config, read_csv, read_json, write_json, write_text
from .figures import new_figure, save_figure

__all__ = ["summarise_sweep"]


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
