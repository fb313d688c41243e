"""MOEA vs RL like with like: same observation and action modes, same wall clock, over seeds.

    python bench/moea_vs_rl.py --preset paper  --seeds 0 1 2 --out runs/mvr_paper  --docs docs/results/moea_vs_rl_paper.md
    python bench/moea_vs_rl.py --preset gentle --seeds 0 1 2 --out runs/mvr_gentle --docs docs/results/moea_vs_rl_gentle.md

Per seed: the MOEA run of the preset (``assistive-arm train --preset P --seed S``), then the RL
side on that run's tasks, wall clock, observation mode, action mode and stability
(``assistive-arm rl --match MOEA_RUN --seed S --n-seeds 1``: one PPO per task profile), then
``assistive-arm compare`` of the two (OUT/compare_s<S>/comparison.md). Runs already finished in
OUT are reused. Prints, and with ``--docs`` writes, the indicators over the seeds: mean with a
95 % t-interval. Run it alone on the machine: both sides are timed.
"""

from __future__ import annotations

import datetime
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import tyro

import assistive_arm_gym
from assistive_arm_gym.report.compare import compare_runs
from assistive_arm_gym.report.compare_files import write_comparison
from assistive_arm_gym.report.sweep import commit_of, interval_text, machine_line
from assistive_arm_gym.rundir.contents import read_config
from assistive_arm_gym.rundir.files import write_atomic, write_text
from assistive_arm_gym.util.cli_help import description, optional

SETS = (
    ("moea_front", "MOEA front (all members)"),
    ("moea_picks", "MOEA profile picks (validated, selected.json)"),
    ("moea_asf", "MOEA, ASF picks at the RL profiles' weights"),
    ("ppo", "RL policies (one per profile)"),
    ("reference", "Classical reference (IK + minimum jerk, its front)"),
)


def finished(run: Path) -> bool:
    try:
        return (run / "front.csv").is_file() and read_config(run).get("status") == "finished"
    except ValueError:
        return False


def command(*args: object) -> None:
    argv = [sys.executable, "-m", "assistive_arm_gym.commands", *map(str, args)]
    print("$ assistive-arm", " ".join(argv[3:]), flush=True)
    subprocess.run(argv, check=True)


@dataclass(frozen=True)
class MoeaVsRl:
    """The runs to compare."""

    preset: str = "paper"
    """The MOEA run's preset."""
    seeds: tuple[int, ...] = (0, 1, 2)
    """One MOEA run and one RL run per seed."""
    algo: Literal["ppo", "capql"] = "ppo"
    """The RL algorithm."""
    out: Path = Path("runs/moea_vs_rl")
    """Where the runs and comparisons go."""
    docs: Annotated[Path | None, optional("PAGE")] = None
    """Also write the page here."""
    quick: bool = False
    """Tiny runs on both sides (a smoke test; figures mean nothing)."""


def main() -> None:
    args = tyro.cli(MoeaVsRl, description=description(__doc__))
    quick = ["--quick"] if args.quick else []
    rows = []
    for seed in args.seeds:
        moea, rl = args.out / f"moea_s{seed}", args.out / f"rl_s{seed}"
        if not finished(moea):
            command(
                "train", "--preset", args.preset, "--seed", seed, "--out", moea,
                "--overwrite", "--no-progress", "--no-figures", *quick,
            )  # fmt: skip
        if not finished(rl):
            command(
                "rl", "--algo", args.algo, "--match", moea, "--seed", seed, "--n-seeds", 1, "--out", rl,
                "--overwrite", "--no-progress", "--no-tensorboard", *quick,
            )  # fmt: skip
        cmp = compare_runs(moea, rl)
        write_comparison(cmp, args.out / f"compare_s{seed}")
        if not cmp.modes["equal"]:
            raise SystemExit(f"seed {seed}: {cmp.modes['verdict']}")
        ind, b = cmp.indicators, cmp.budgets
        rows.append(
            {
                "seed": seed,
                **{f"{k}_{m}": ind[k][m] for k, _ in SETS for m in ("hv", "eu", "success", "size")},
                "moea_wall_s": float(b["moea"]["wall_clock_s"]),
                "rl_wall_s": float(b["ppo"]["wall_clock_s"]),
                "moea_env_steps": int(b["moea"]["env_steps"]),
                "rl_env_steps": int(b["ppo"]["env_steps"]),
                "modes": cmp.modes,
                "rl_name": cmp.rl,
                "machine": read_config(moea).get("machine", {}),
                "heldout_tasks": int(cmp.heldout.success.shape[1]),
                "preferences": len(cmp.utility_weights),
            }
        )
        print(
            f"seed {seed}: HV held-out MOEA {ind['moea_front']['hv']:.4f}, {cmp.rl} {ind['ppo']['hv']:.4f}, "
            f"reference {ind['reference']['hv']:.4f}; wall clock {b['moea']['wall_clock_s']:.1f} s vs "
            f"{b['ppo']['wall_clock_s']:.1f} s",
            flush=True,
        )
    md = page(args, rows)
    print(md)
    if args.docs:
        curves = args.out / f"compare_s{rows[0]['seed']}" / "figures" / "learning_curves.png"
        write_atomic(args.docs.with_suffix(".png"), lambda f: f.write(curves.read_bytes()), binary=True)
        write_text(args.docs, md)
        print(f"{args.docs} and its figure written")
    mean = {k: sum(r[k] for r in rows) / len(rows) for k in ("moea_picks_hv", "ppo_hv", "reference_hv")}
    print(
        f"moea_picks_hv={mean['moea_picks_hv']:.4f} rl_hv={mean['ppo_hv']:.4f} "
        f"reference_hv={mean['reference_hv']:.4f} seeds={len(rows)}"
    )


def page(args: MoeaVsRl, rows: list[dict]) -> str:
    seeds = [r["seed"] for r in rows]
    modes, rl = rows[0]["modes"]["moea"], rows[0]["rl_name"]
    regenerate = (
        f"python bench/moea_vs_rl.py --preset {args.preset} --seeds {' '.join(map(str, seeds))}"
        + (f" --algo {args.algo}" if args.algo != "ppo" else "")
        + (" --quick" if args.quick else "")
        + (f" --docs {args.docs}" if args.docs else "")
    )
    L = [
        f"# MOEA vs {rl}, like with like: preset `{args.preset}`{' (--quick)' if args.quick else ''}",
        "",
        f"{datetime.date.today().isoformat()}, commit `{commit_of(Path(assistive_arm_gym.__file__).parent)}`, seeds {seeds}, "
        f"machine: {machine_line([r['machine'] for r in rows])}. Regenerate: `{regenerate}`.",
        "",
        f"Both sides observe `{modes['obs_mode']}` and act in `{modes['action_mode']}` mode, are judged by the same "
        f"objectives and evaluator, and get the same wall clock: per seed the MOEA run of the preset, then {rl} "
        f"with `assistive-arm rl --match` (that run's tasks, wall clock, modes and stability; one {rl} policy per "
        f"task profile). Scored on the MOEA run's {rows[0]['heldout_tasks']} held-out tasks; every set's hypervolume "
        f"under the MOEA run's normalisation. EU: expected linear utility over {rows[0]['preferences']} preferences "
        "(higher is better). "
        "Success: mean held-out success of the set's members.",
        "",
        f"## Over {len(rows)} seeds: mean [95 % t-interval]",
        "",
        "| set | members | HV (held-out) | EU | held-out success |",
        "|---|---|---|---|---|",
    ]
    for key, label in SETS:
        col = [r[f"{key}_size"] for r in rows]
        L.append(
            f"| {label} | {interval_text(col, '.0f')} | {interval_text([r[f'{key}_hv'] for r in rows])} | "
            f"{interval_text([r[f'{key}_eu'] for r in rows])} | "
            f"{interval_text([r[f'{key}_success'] for r in rows], '.1f', 100, ' %', (0, 1))} |"
        )
    L += [
        "",
        "| side | wall clock (s) | env steps |",
        "|---|---|---|",
        f"| MOEA | {interval_text([r['moea_wall_s'] for r in rows], '.1f')} | "
        f"{interval_text([r['moea_env_steps'] for r in rows], ',.0f')} |",
        f"| {rl} | {interval_text([r['rl_wall_s'] for r in rows], '.1f')} | "
        f"{interval_text([r['rl_env_steps'] for r in rows], ',.0f')} |",
        "",
        "## Per seed",
        "",
        f"| seed | HV MOEA front | HV MOEA picks | HV {rl} | HV reference | success MOEA picks | success {rl} | "
        f"wall clock MOEA / {rl} (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        L.append(
            f"| {r['seed']} | {r['moea_front_hv']:.4f} | {r['moea_picks_hv']:.4f} | {r['ppo_hv']:.4f} | "
            f"{r['reference_hv']:.4f} | {100 * r['moea_picks_success']:.1f} % | {100 * r['ppo_success']:.1f} % | "
            f"{r['moea_wall_s']:.1f} / {r['rl_wall_s']:.1f} |"
        )
    wins = sum(r["moea_picks_hv"] > r["ppo_hv"] for r in rows)
    L += [
        "",
        f"The MOEA's validated profile picks have the higher held-out hypervolume than the {rl} policies on "
        f"{wins} of {len(rows)} seeds. Each seed's full comparison (every policy, its interval, the figures) is "
        "`compare_s<seed>/comparison.md` in the bench's output directory.",
        "",
    ]
    if args.docs:
        L += [f"![Learning curves of both sides against wall clock, seed {seeds[0]}]({args.docs.with_suffix('.png').name})", ""]
    return "\n".join(L)


if __name__ == "__main__":
    main()
