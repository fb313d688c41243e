"""How good the evolved controllers are, judged as a robotics reviewer would.

    python training/moea_ffnn.py --preset gentle --out runs/gentle
    python bench/quality.py runs/gentle --paper runs/paper --ppo runs/ppo

On the same ``--heldout`` tasks (default 500, drawn with the run's held-out seed, never
trained on), each run's front is evaluated in float64 under its own objective, beside the
classical reference (IK + minimum jerk, joint space and straight line, swept over duration;
``assistive_arm_gym.evaluation.reference``) under the same objective:

* every profile pick's held-out success with its 95 % Wilson interval, and whether a
  reference member (or the balanced PPO policy of ``--ppo``) dominates it;
* the hypervolume of the front and of the reference family's front (the fixed normalisation);
* the glass_of_water pick's motion: peak hand acceleration — the start from rest included —
  over that of a minimum-jerk motion of the same distance and duration (same finite
  differences, same control period), and the hand's speed on arrival; on P1, on P2 and as the
  median over the held-out tasks it reaches.

The same quantities for the reference planner the glass_of_water profile picks from the
reference front are the last row. Writes ``quality.md`` and ``quality.png`` (the paper and
gentle glass_of_water picks' hand speed and acceleration on P1 and P2, Fig. 13 style, beside
the minimum-jerk profile) into ``--out`` and prints last
``min_pick_success=<f> front_hv=<f> reference_hv=<f> glass_peak_accel_ratio=<f> glass_arrival_speed=<f>``
for the first run (the ratio and speed: the worst of P1, P2 and the held-out median).
Figures are measured, never asserted.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
import tyro

import assistive_arm_gym
from assistive_arm_gym.evaluation.evaluator import evaluate_policies
from assistive_arm_gym.evaluation.indicators import dominated_by, hypervolume, wilson_interval
from assistive_arm_gym.evaluation.profiles import PROFILES, select_index
from assistive_arm_gym.evaluation.reference import minimum_jerk_profile, reference_family
from assistive_arm_gym.evaluation.results import Evaluation
from assistive_arm_gym.loading.run import RunSet, load_run
from assistive_arm_gym.report.data import hand_motion, trajectory_data
from assistive_arm_gym.report.figures import new_figure, save_figure
from assistive_arm_gym.rundir.files import RunError, read_json, write_text
from assistive_arm_gym.sim.tasks import Task, paper_task, sample_tasks
from assistive_arm_gym.util.cli_help import optional

GLASS = "glass_of_water"


@dataclass(frozen=True)
class QualityBench:
    """Controller quality of MOEA runs against the classical reference on held-out tasks."""

    run: tyro.conf.Positional[str]
    """The MOEA run to judge (typically ``--preset gentle``); its figures are the printed last line."""
    paper: Annotated[str | None, optional("RUN")] = None
    """A ``--preset paper`` run to put beside it."""
    ppo: Annotated[str | None, optional("RUN")] = None
    """A PPO run: its balanced policies must not dominate a profile pick."""
    heldout: int = 500
    """Held-out tasks (drawn with the run's held-out seed, as a run draws its own)."""
    out: str = "bench/results"
    """Where quality.md and quality.png go."""
    docs: Annotated[str | None, optional("PAGE")] = None
    """Also publish quality.md as this docs page (the figure beside it, as quality.png)."""


@dataclass
class Motion:
    """Peak acceleration over the minimum-jerk motion's, and arrival speed (m/s), per task."""

    ratio: np.ndarray
    arrival: np.ndarray
    reached: np.ndarray


def minimum_jerk_line(hand: np.ndarray) -> np.ndarray:
    """Hand positions (n + 1, 3) of a minimum-jerk motion of the same distance and duration as ``hand``
    (n + 1, 3): along a line, one per control period."""
    n = len(hand) - 1
    dist = np.linalg.norm(hand[-1] - hand[0])
    return np.outer(minimum_jerk_profile(n) * dist, [1.0, 0.0, 0.0])


def motion(ev: Evaluation, tasks: list[Task], dt: float) -> Motion:
    """The glass quantities of every recorded rollout of one policy (row 0 of ``ev``)."""
    tr = ev.trajectories
    assert tr is not None
    ratio, arrival = np.full(len(tasks), np.nan), np.full(len(tasks), np.nan)
    for k in range(len(tasks)):
        hand = tr.hand[0, k, : int(tr.steps[0, k]) + 1]
        _, speed, accel = hand_motion(hand, dt)  # the start from rest included
        mj_peak = hand_motion(minimum_jerk_line(hand), dt)[2].max()
        ratio[k] = accel.max() / mj_peak if mj_peak > 0 else np.inf
        arrival[k] = speed[-1]
    return Motion(ratio, arrival, ev.success[0].astype(bool))


def _policy_motion(policy, tasks: list[Task], rs: RunSet) -> Motion:
    ev = evaluate_policies([policy], tasks, rs.spec, rs.objective, record=True)
    return motion(ev, tasks, rs.spec.dt)


def judge(rs: RunSet, held: list[Task], ppo: RunSet | None) -> dict:
    """One run's row: picks, hypervolumes, the glass pick's motion, the reference's glass planner."""
    ev = evaluate_policies(rs.policies, held, rs.spec, rs.objective)
    fam = reference_family(held, spec=rs.spec, cfg=rs.objective)
    ppo_F = np.zeros((0, 3))
    if ppo is not None:
        bal = [p for p, r in zip(ppo.policies, ppo.rows) if r.get("profile") == "balanced"]
        if bal:
            ppo_F = evaluate_policies(bal, held, rs.spec, rs.objective).objectives
    selected = read_json(rs.path / "selected.json")
    ids = rs.front.ids
    K = len(held)
    picks = {}
    for name, s in selected.items():
        i = ids.index(s["id"])
        lo, hi = wilson_interval(ev.success[i].sum(), K)
        f = ev.objectives[i]
        picks[name] = {
            "id": s["id"],
            "success": float(ev.success_rate[i]),
            "ci": (float(lo), float(hi)),
            "objectives": f,
            "dominated_by": [fam.names[j] for j in dominated_by(f, fam.F)] + ["PPO balanced"] * len(dominated_by(f, ppo_F)),
        }
    p1p2 = [paper_task("P1", rs.spec), paper_task("P2", rs.spec)]
    gi = ids.index(selected[GLASS]["id"])
    glass = {"P1/P2": _policy_motion(rs.policies[gi], p1p2, rs), "heldout": _policy_motion(rs.policies[gi], held, rs)}
    ri = int(fam.front[select_index(fam.F[fam.front], PROFILES[GLASS])])
    ref = fam.planners[ri]
    ref_glass = {"P1/P2": _policy_motion(ref, p1p2, rs), "heldout": _policy_motion(ref, held, rs)}
    return {
        "run": rs,
        "picks": picks,
        "front_hv": hypervolume(ev.objectives),
        "reference_hv": hypervolume(fam.F[fam.front]),
        "not_dominated": int(sum(len(dominated_by(f, fam.F)) == 0 for f in ev.objectives)),
        "front_size": len(ids),
        "glass": glass,
        "ref_name": ref.name,
        "ref_success": float(fam.evaluation.success_rate[ri]),
        "ref_objectives": fam.F[ri],
        "ref_glass": ref_glass,
    }


def _glass_cells(g: dict[str, Motion]) -> tuple[list[float], list[float]]:
    """(ratio, arrival) on P1, P2 and the held-out median over reached tasks."""
    p, h = g["P1/P2"], g["heldout"]
    r = h.reached
    ratio = [float(p.ratio[0]), float(p.ratio[1]), float(np.median(h.ratio[r])) if r.any() else np.nan]
    arr = [float(p.arrival[0]), float(p.arrival[1]), float(np.median(h.arrival[r])) if r.any() else np.nan]
    return ratio, arr


def _plot(rows: list[dict], path: Path) -> None:
    """Hand speed and acceleration of each run's glass pick on P1 and P2, beside minimum jerk."""
    fig = new_figure(12, 6.5)
    axes = fig.subplots(2, 2, sharex="col")
    for c, task_name in enumerate(("P1", "P2")):
        for n, row in enumerate(rows):
            rs = row["run"]
            i = rs.front.ids.index(row["picks"][GLASS]["id"])
            d = trajectory_data(rs.policies[i], paper_task(task_name, rs.spec), rs.spec, rs.objective)
            label = f"{rs.config['config'].get('preset', rs.path.name)} glass pick"
            axes[0, c].plot(d["t"], d["speed"], f"C{n}-", label=label)
            axes[1, c].plot(d["t"], d["accel"], f"C{n}-", label=label)
            # the minimum-jerk motion of the same distance and duration
            _, mj_speed, mj_accel = hand_motion(minimum_jerk_line(d["hand"]), d["dt"])
            axes[0, c].plot(d["t"], mj_speed, f"C{n}:", label=f"minimum jerk, {d['steps']} steps")
            axes[1, c].plot(d["t"], mj_accel, f"C{n}:")
        axes[0, c].set_title(task_name)
        axes[1, c].set_xlabel("t (s)")
    axes[0, 0].set_ylabel("hand speed (m/s)")
    axes[1, 0].set_ylabel("hand acceleration (m/s²)")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    axes[0, 1].legend(fontsize=8)
    save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    cfg = tyro.cli(QualityBench, args=argv)
    try:
        runs = [load_run(cfg.run, "moea")] + ([load_run(cfg.paper, "moea")] if cfg.paper else [])
        ppo = load_run(cfg.ppo, "rl") if cfg.ppo else None
    except RunError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if cfg.heldout < 1:
        print(f"error: --heldout must be >= 1, got {cfg.heldout}", file=sys.stderr)
        return 2
    seed = int(runs[0].config["config"].get("heldout_seed", 1_000_003))
    held = sample_tasks(np.random.default_rng(seed), cfg.heldout, runs[0].spec)
    rows = [judge(rs, held, ppo) for rs in runs]
    out = Path(cfg.out)
    save_figure_path = out / "quality.png"
    _plot(rows, save_figure_path)

    from assistive_arm_gym.report.sweep import commit_of, machine_line

    command = f"python bench/quality.py {cfg.run}" + "".join(
        f" --{k} {v}" for k, v in (("paper", cfg.paper), ("ppo", cfg.ppo), ("docs", cfg.docs)) if v
    )
    names = ", ".join(f"`{rs.path.name}` (seed {rs.config['config'].get('seed')})" for rs in runs)
    L = [
        f"# Controller quality on {cfg.heldout} held-out tasks",
        "",
        f"{time.strftime('%Y-%m-%d')}, commit `{commit_of(Path(assistive_arm_gym.__file__).parent)}`, the runs' machine: "
        f"{machine_line([rs.config.get('machine', {}) for rs in runs])}; runs "
        f"{names}. Regenerate: `{command}`.",
        "",
        "Each run under its own objective; the reference is the IK + minimum-jerk family under the same objective.",
        "Glass pick: peak acceleration over a minimum-jerk motion's (same distance, duration), arrival speed (m/s),",
        "on P1 / P2 / the held-out median of reached tasks.",
        "",
        "| run | stability | front HV | reference HV | front members not dominated by the reference | "
        "pick success (95 % CI) | picks dominated | glass peak-accel ratio | glass arrival speed |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        rs = row["run"]
        ratio, arr = _glass_cells(row["glass"])
        succ = "; ".join(f"{n} {p['success']:.1%} ({p['ci'][0]:.1%}–{p['ci'][1]:.1%})" for n, p in row["picks"].items())
        dom = ", ".join(f"{n} by {len(p['dominated_by'])}" for n, p in row["picks"].items() if p["dominated_by"]) or "none"
        L.append(
            f"| {rs.path.name} ({rs.config['config'].get('preset', '?')}) | {rs.objective.stability} | {row['front_hv']:.4f} | "
            f"{row['reference_hv']:.4f} | {row['not_dominated']} of {row['front_size']} | {succ} | {dom} | "
            f"{' / '.join(f'{x:.2f}' for x in ratio)} | {' / '.join(f'{x:.3f}' for x in arr)} |"
        )
    for row in rows:
        ratio, arr = _glass_cells(row["ref_glass"])
        L.append(
            f"| reference: {row['ref_name']} (its glass pick, {row['run'].objective.stability} objective) | "
            f"{row['run'].objective.stability} | | {row['reference_hv']:.4f} | | {row['ref_success']:.1%} | | "
            f"{' / '.join(f'{x:.2f}' for x in ratio)} | {' / '.join(f'{x:.3f}' for x in arr)} |"
        )
    L += ["", "![glass_of_water picks, hand speed and acceleration](quality.png)", ""]
    write_text(out / "quality.md", "\n".join(L))
    print("\n".join(L))
    first = rows[0]
    ratio, arr = _glass_cells(first["glass"])
    print(f"quality.md and quality.png written to {out}/")
    if cfg.docs:
        import shutil

        page = Path(cfg.docs)
        write_text(page, "\n".join(L))
        shutil.copyfile(save_figure_path, page.parent / "quality.png")
        print(f"{page} written")
    print(
        f"min_pick_success={min(p['success'] for p in first['picks'].values()):.4f} front_hv={first['front_hv']:.4f} "
        f"reference_hv={first['reference_hv']:.4f} glass_peak_accel_ratio={max(ratio):.3f} glass_arrival_speed={max(arr):.4f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
