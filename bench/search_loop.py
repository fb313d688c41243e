"""The main job's search loop, old code against new, side by side in one run: where the main process's time goes.

    git worktree add /tmp/old <commit>                     # the code to compare with
    python bench/search_loop.py --old /tmp/old             # paper and best presets, seeds 0 1 2 (about 15 minutes)
    python bench/search_loop.py --old /tmp/old --presets paper --seeds 0 1 2 3 4 --docs docs/results/search_loop.md
    python bench/search_loop.py --quick                    # this checkout alone, a tiny run (for the tests)

For every preset and seed it runs the main job (``assistive-arm train --preset P --seed S``, its
defaults, figures off) once with the code of ``--old`` (``PYTHONPATH`` pointing there) and once
with this checkout, one after the other, and reads what each run's ``config.json`` records: the
search's wall clock and the main process's split — mating (ask), handing the offspring to the workers
(transfer), survival (tell), waiting for the evaluations, the rest (archive, migration, history's
hypervolumes, checkpoints) — the arm-steps the workers simulated per second of their compute, the
run's peak memory (the largest process, from ``wait4``) and whether the two runs' fronts
(``front.csv``) are byte-identical. Prints one line per run, then per preset the means with 95 %
intervals over the seeds, and last ``paper_wall_ratio=<float> paper_waiting_share=<float>
best_wall_ratio=<float> fronts_identical=<k>/<n>`` (a ratio is new / old, NaN without ``--old``).

Timings are only figures when nothing else runs on the machine. Figures are printed, never asserted.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
import tyro

from assistive_arm_gym.evaluation.indicators import mean_interval
from assistive_arm_gym.util.cli_help import optional

ROOT = Path(__file__).resolve().parent.parent
OWN = ("mating", "transfer", "survival")
"""The main process's own work in the search loop (besides waiting for the evaluations)."""


@dataclass(frozen=True)
class LoopBench:
    old: Annotated[str | None, optional("DIR")] = None
    """A checkout of the code to compare with (``git worktree add DIR COMMIT``); default: this checkout alone."""
    presets: tuple[str, ...] = ("paper", "best")
    """Presets to run (their defaults: the paper preset is the main job)."""
    seeds: tuple[int, ...] = (0, 1, 2)
    workers: int = 0
    """Evaluation workers of each run (0: one per core)."""
    quick: bool = False
    """A tiny run of this checkout (``--quick`` of the trainer), for the tests."""
    docs: Annotated[str | None, optional("FILE.md")] = None
    """Also write the tables to this Markdown file."""


def run_job(code: Path, preset: str, seed: int, workers: int, quick: bool, out: Path) -> dict:
    """One main job with the code in ``code``: what its ``config.json`` says, its peak memory and its front."""
    cmd = [sys.executable, "-m", "assistive_arm_gym.commands", "train", "--preset", preset, "--seed", str(seed)]
    cmd += ["--out", str(out), "--no-progress", "--no-figures", "--workers", str(workers)] + (["--quick"] if quick else [])
    env = {**os.environ, "PYTHONPATH": str(code)}
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=code, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    _, status, usage = os.wait4(proc.pid, 0)
    job_s = time.perf_counter() - t0
    err = proc.stderr.read() if proc.stderr else ""
    if status != 0:
        raise SystemExit(f"{' '.join(cmd)} failed in {code}:\n{err[-2000:]}")
    extra = json.loads((out / "config.json").read_text())
    t = extra["timings_s"]
    wall = extra["wall_clock_s"]
    own = {k: t.get(k, 0.0) for k in OWN}
    rest = sum(v for k, v in t.items() if k not in (*OWN, "evaluation_wait", "evaluation_work"))
    return {
        "wall": wall,
        "job": job_s,
        **own,
        "waiting": t["evaluation_wait"],
        "rest": rest,
        "waiting_share": t["evaluation_wait"] / max(wall, 1e-9),
        "steps_per_worker_s": extra["env_steps"] / max(t["evaluation_work"], 1e-9),
        "peak_mib": usage.ru_maxrss / 1024,
        "front": (out / "front.csv").read_bytes(),
    }


def interval(values) -> str:
    m, lo, hi = mean_interval(values)
    return f"{m:.3g} [{lo:.3g}, {hi:.3g}]" if np.isfinite(lo) else f"{m:.3g}"


def main(argv: list[str] | None = None) -> None:
    cfg = tyro.cli(LoopBench, args=argv, description=__doc__)
    sides = {"new": ROOT} if cfg.old is None else {"old": Path(cfg.old).resolve(), "new": ROOT}
    for code in sides.values():
        if not (code / "assistive_arm_gym" / "__init__.py").is_file():
            raise SystemExit(f"--old {code}: not a checkout of assistive_arm_gym (no assistive_arm_gym/__init__.py)")
    results: dict[tuple[str, str], list[dict]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for preset in cfg.presets:
            for seed in cfg.seeds:
                for side, code in sides.items():  # side by side: old, then new, on each seed
                    r = run_job(code, preset, seed, cfg.workers, cfg.quick, Path(tmp) / f"{side}-{preset}-{seed}")
                    results.setdefault((preset, side), []).append(r)
                    print(
                        f"{preset} seed {seed} {side}: search {r['wall']:.1f} s (mating {r['mating']:.1f}, transfer "
                        f"{r['transfer']:.1f}, survival {r['survival']:.1f}, waiting {r['waiting']:.1f}, rest {r['rest']:.1f}); "
                        f"waiting {r['waiting_share']:.1%} of the main process; "
                        f"{r['steps_per_worker_s'] / 1e6:.1f} M arm-steps/s per worker; peak {r['peak_mib']:.0f} MiB",
                        flush=True,
                    )
    lines = [
        "| preset | code | search wall s | mating s | transfer s | survival s | waiting s | rest s | waiting share "
        "| M arm-steps/s per worker | peak MiB |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (preset, side), rs in results.items():
        cols = [interval([r[k] for r in rs]) for k in ("wall", "mating", "transfer", "survival", "waiting", "rest")]
        share = interval([100 * r["waiting_share"] for r in rs])
        speed = interval([r["steps_per_worker_s"] / 1e6 for r in rs])
        peak = interval([r["peak_mib"] for r in rs])
        lines.append(f"| {preset} | {side} | {' | '.join(cols)} | {share} % | {speed} | {peak} |")
    ratios, identical, compared = {}, 0, 0
    if "old" in sides:
        lines += ["", "| preset | new / old search wall (paired over seeds) | fronts byte-identical |", "|---|---|---|"]
        for preset in cfg.presets:
            old, new = results[(preset, "old")], results[(preset, "new")]
            paired = [n["wall"] / o["wall"] for o, n in zip(old, new)]
            same = sum(o["front"] == n["front"] for o, n in zip(old, new))
            identical, compared = identical + same, compared + len(old)
            ratios[preset] = float(np.mean(paired))
            lines.append(f"| {preset} | {interval(paired)} | {same} / {len(old)} |")
    table = "\n".join(lines)
    print(table)
    if cfg.docs:
        Path(cfg.docs).parent.mkdir(parents=True, exist_ok=True)
        args = list(sys.argv[1:] if argv is None else argv)
        if cfg.old is not None:  # a path on this machine: the page names it OLD
            args = ["OLD" if a == cfg.old else a for a in args]
        Path(cfg.docs).write_text(
            f"Measured with `python bench/search_loop.py {' '.join(args)}` (OLD: the checkout compared with) "
            f"on {os.cpu_count()} cores; seeds {list(cfg.seeds)}; mean [95 % interval] over the seeds.\n\n{table}\n"
        )
    paper = [r["waiting_share"] for r in results.get(("paper", "new"), [])]
    print(
        f"paper_wall_ratio={ratios.get('paper', float('nan')):.4f} "
        f"paper_waiting_share={float(np.mean(paper)) if paper else float('nan'):.4f} "
        f"best_wall_ratio={ratios.get('best', float('nan')):.4f} fronts_identical={identical}/{compared}"
    )


if __name__ == "__main__":
    main()
