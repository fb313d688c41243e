"""The scene preset judged on its held-out tasks against the collision-aware classical reference.

    assistive-arm sweep --preset scene --seeds 0 1 2 --out runs/sweep_scene
    python bench/scene.py runs/sweep_scene/seed0 runs/sweep_scene/seed1 runs/sweep_scene/seed2

Every run is evaluated in its own scene (float64) on its held-out tasks (the preset's 500, half of them
with a straight line that collides), beside ``planning.ScenePlanner`` (OMPL's RRT-Connect, then
minimum-jerk timing at the joint speed limits) swept over its shortest duration (one plan per task,
timed at each duration: the reference family). Per run and pick: held-out success with its 95 %
Wilson interval, success on the tasks whose straight line collides, collisions, and whether a
reference member dominates the pick in (mean steps, mean f_distance, mean peak hand acceleration) on
the tasks the pick reaches, and a ``"checked_via"`` pick's network alone (its via points unchecked:
how often the safety filter stepped in); per run the front's held-out hypervolume and the reference family's (a
failed task's f_time counted as a miss's 200 steps). Then mean and range over the
runs. Writes ``scene.md`` into ``--out`` (and ``--docs``), and prints last
``min_pick_success=<f> min_pick_success_line_collides=<f> max_pick_collisions=<n> reference_success=<f>
reference_collisions=<n> dominated_picks=<n> hv_front_minus_reference=<f>`` (worst over the runs).
Figures are measured, never asserted.
"""

from __future__ import annotations

import pickle
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Annotated

import numpy as np
import tyro

import assistive_arm_gym
from assistive_arm_gym.evaluation.evaluator import evaluate_policies
from assistive_arm_gym.evaluation.indicators import dominated_by, hypervolume, non_dominated, wilson_interval
from assistive_arm_gym.evaluation.results import Evaluation
from assistive_arm_gym.loading.run import RunSet, load_run
from assistive_arm_gym.report.data import hand_motion
from assistive_arm_gym.rundir.files import RunError, read_json, write_text
from assistive_arm_gym.sim.tasks import straight_line_collides
from assistive_arm_gym.util.cli_help import optional


@dataclass(frozen=True)
class SceneBench:
    """Scene-preset runs against the OMPL reference on their held-out tasks."""

    runs: tyro.conf.Positional[tuple[str, ...]]
    """Finished MOEA runs trained in a scene (typically ``--preset scene``, one per seed)."""
    reference_steps: tuple[int, ...] = (4, 20, 40, 60, 80)
    """The reference family: ScenePlanner's shortest duration, in control periods."""
    seconds: float = 2.0
    """OMPL's planning time per task."""
    out: str = "bench/results"
    """Where scene.md goes."""
    docs: Annotated[str | None, optional("PAGE")] = None
    """Also publish scene.md as this docs page."""


def peak_acceleration(ev: Evaluation, dt: float) -> np.ndarray:
    """The hand's peak acceleration (the start from rest included) of each policy on each task, (P, K)."""
    tr = ev.trajectories
    assert tr is not None
    P, K = tr.steps.shape
    peak = np.zeros((P, K))
    for p in range(P):
        for k in range(K):
            hand = tr.hand[p, k, : int(tr.steps[p, k]) + 1]
            peak[p, k] = hand_motion(hand, dt)[2].max() if len(hand) > 1 else 0.0
    return peak


def per_task_triple(ev: Evaluation, dt: float) -> np.ndarray:
    """(steps, f_distance, peak acceleration) of each policy on each task, (P, K, 3): what a pick is compared in."""
    return np.concatenate([ev.per_task[:, :, :2], peak_acceleration(ev, dt)[:, :, None]], axis=2)


def failures_as_misses(ev: Evaluation, max_steps: int) -> np.ndarray:
    """Mean objectives (P, 3) with every failed task's f_time at ``max_steps``, as a miss in free space scores: a
    collision ends its episode early, and must not look quicker than a motion that arrives."""
    per = ev.per_task.copy()
    per[..., 0] = np.where(ev.success, per[..., 0], float(max_steps))
    return per.mean(axis=1)


def reference(rs: RunSet, steps: tuple[int, ...], seconds: float, cache: Path) -> tuple[list, Evaluation, float]:
    """The reference family on the run's held-out tasks; the plans are kept in ``cache`` (a pickle of the
    planner's paths, by task) so that a second bench of the same tasks does not plan again."""
    from assistive_arm_gym.evaluation.planning import ScenePlanner

    kept = pickle.loads(cache.read_bytes()) if cache.is_file() else {"paths": {}, "plan_s": 0.0}
    paths: dict = kept["paths"]
    planners = [
        ScenePlanner(steps=n, spec=rs.spec, scene=rs.scene, seconds=seconds, paths=paths, stay_on_failure=True) for n in steps
    ]
    planned, t0 = len(paths), time.perf_counter()
    planners[0].plan(np.array([task.start_q for task in rs.heldout_tasks]), np.array([task.goal for task in rs.heldout_tasks]))
    # the planning time of every kept plan: this bench's counts only if it planned something new
    plan_s = kept["plan_s"] + (time.perf_counter() - t0 if len(paths) > planned else 0.0)
    cache.parent.mkdir(parents=True, exist_ok=True)
    cache.write_bytes(pickle.dumps({"paths": paths, "plan_s": plan_s}))
    ev = evaluate_policies(planners, rs.heldout_tasks, rs.spec, rs.objective, record=True, scene=rs.scene)
    return planners, ev, plan_s


def judge(rs: RunSet, ref_ev: Evaluation, hard: np.ndarray) -> dict:
    ev = evaluate_policies(rs.policies, rs.heldout_tasks, rs.spec, rs.objective, scene=rs.scene)
    K = len(rs.heldout_tasks)
    ref_tasks = per_task_triple(ref_ev, rs.spec.dt)
    selected = read_json(rs.path / "selected.json")
    # only the picks' motions are recorded (the front's hypervolume needs its objectives alone)
    picked = sorted({rs.front.ids.index(s["id"]) for s in selected.values()})
    recorded = evaluate_policies(
        [rs.policies[i] for i in picked], rs.heldout_tasks, rs.spec, rs.objective, record=True, scene=rs.scene
    )
    tasks = dict(zip(picked, per_task_triple(recorded, rs.spec.dt)))
    # a "checked_via" pick's network alone, its via points unchecked: what the safety filter stopped
    checked = [i for i in picked if rs.policies[i].action_mode == "checked_via"]
    alone = {}
    if checked:
        unchecked = [replace(rs.policies[i], action_mode="joint_via") for i in checked]
        ev_alone = evaluate_policies(unchecked, rs.heldout_tasks, rs.spec, rs.objective, scene=rs.scene)
        alone = {i: (float(ev_alone.success[j].mean()), int(ev_alone.collision[j].sum())) for j, i in enumerate(checked)}
    picks = {}
    for name, s in selected.items():
        i = rs.front.ids.index(s["id"])
        ok = ev.success[i]
        # compared where the pick arrives (the reference arrives everywhere): its failures are counted apart
        both = ok & ref_ev.success.all(axis=0)
        triple, ref_triple = tasks[i][both].mean(axis=0), ref_tasks[:, both].mean(axis=1)
        lo, hi = wilson_interval(ok.sum(), K)
        hlo, hhi = wilson_interval(ok[hard].sum(), max(int(hard.sum()), 1))
        picks[name] = {
            "id": s["id"],
            "success": float(ok.mean()),
            "ci": (float(lo), float(hi)),
            "hard": float(ok[hard].mean()) if hard.any() else float("nan"),
            "hard_ci": (float(hlo), float(hhi)),
            "collisions": int(ev.collision[i].sum()),
            "dominated": len(dominated_by(triple, ref_triple)) > 0,
            "triple": triple,
            "alone": alone.get(i),
        }
    max_steps = int(rs.config["config"].get("max_steps", 200))
    ref_F = failures_as_misses(ref_ev, max_steps)
    return {
        "run": rs,
        "picks": picks,
        "front_hv": hypervolume(failures_as_misses(ev, max_steps)),
        "reference_hv": hypervolume(ref_F[non_dominated(ref_F)]),
    }


def _f(x: float) -> str:
    return f"{100 * x:.1f} %"


def write_markdown(rows: list[dict], planners: list, ref_ev: Evaluation, hard: np.ndarray, plan_s: float, path: Path) -> Path:
    rs0 = rows[0]["run"]
    K = len(rs0.heldout_tasks)
    import datetime

    from assistive_arm_gym.report.sweep import commit_of, machine_line

    seeds = ", ".join(str(r["run"].config["config"].get("seed")) for r in rows)
    presets = sorted({str(r["run"].config["config"].get("preset")) for r in rows})
    L = [
        "# The scene preset against the collision-aware reference",
        "",
        f"{datetime.date.today().isoformat()}, commit `{commit_of(Path(assistive_arm_gym.__file__).parent)}`, "
        f"preset {', '.join(presets)}, seeds {seeds}; runs trained on: "
        f"{machine_line([r['run'].config.get('machine', {}) for r in rows])}. Regenerate: "
        "`assistive-arm sweep --preset scene --seeds 0 1 2 --out runs/sweep_scene`, then "
        "`python bench/scene.py runs/sweep_scene/seed0 runs/sweep_scene/seed1 runs/sweep_scene/seed2 --docs "
        f"docs/results/scene.md`. Scene `{rs0.scene.name}`; {K} held-out tasks, {int(hard.sum())} of "
        "them with a straight line that collides; every policy evaluated in float64 in the scene (a collision fails "
        "the task).",
        "",
        "## Reference: ScenePlanner (OMPL RRT-Connect + minimum-jerk timing)",
        "",
        f"One plan per task ({plan_s:.0f} s of planning for the {K} tasks, kept in `scene_plans.pkl` for the next bench "
        "of the same tasks), timed at each shortest duration; a task without a plan in the time given is a failure.",
        "",
        "| planner | success | collisions | mean steps | mean f_distance | mean peak accel (m/s²) |",
        "|---|---|---|---|---|---|",
    ]
    tri = per_task_triple(ref_ev, rs0.spec.dt).mean(axis=1)
    for j, p in enumerate(planners):
        L.append(
            f"| {p.name} | {_f(ref_ev.success_rate[j])} | {int(ref_ev.collision[j].sum())} | {tri[j, 0]:.1f} | "
            f"{tri[j, 1]:.4f} | {tri[j, 2]:.2f} |"
        )
    L += [
        "",
        "## Picks, per run",
        "",
        "| run | pick | held-out success [95 % CI] | straight line collides: success [CI] | collisions | "
        "steps / f_distance / peak accel where it arrives | dominated there by the reference | "
        "its network alone (via unchecked): success / collisions |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        for name, p in r["picks"].items():
            t = p["triple"]
            alone = "—" if p["alone"] is None else f"{_f(p['alone'][0])} / {p['alone'][1]}"
            L.append(
                f"| {r['run'].path.name} | {name} | {_f(p['success'])} [{_f(p['ci'][0])}, {_f(p['ci'][1])}] | "
                f"{_f(p['hard'])} [{_f(p['hard_ci'][0])}, {_f(p['hard_ci'][1])}] | {p['collisions']} | "
                f"{t[0]:.1f} / {t[1]:.4f} / {t[2]:.2f} | {'yes' if p['dominated'] else 'no'} | {alone} |"
            )
    L += ["", "## Over the runs (mean [min, max])", "", "| quantity | value |", "|---|---|"]

    def span(v: list[float], pct: bool = True) -> str:
        a = np.asarray(v, float)
        fmt = _f if pct else (lambda x: f"{x:.4f}")
        return f"{fmt(a.mean())} [{fmt(a.min())}, {fmt(a.max())}]"

    worst = [min(p["success"] for p in r["picks"].values()) for r in rows]
    worst_hard = [min(p["hard"] for p in r["picks"].values()) for r in rows]
    L += [
        f"| worst pick's held-out success | {span(worst)} |",
        f"| worst pick's success where the straight line collides | {span(worst_hard)} |",
        f"| collisions of a pick, of the {K} tasks | {span([p['collisions'] / K for r in rows for p in r['picks'].values()])} |",
        f"| picks dominated by a reference member | {sum(p['dominated'] for r in rows for p in r['picks'].values())} |",
        f"| front HV − reference family HV | {span([r['front_hv'] - r['reference_hv'] for r in rows], pct=False)} |",
        "",
        "A pick is compared with the reference on the held-out tasks it reaches (mean steps, f_distance and peak hand "
        "acceleration there; the reference reaches every task); its failures are the success columns. Hypervolumes under "
        "the fixed normalisation (`indicators.hypervolume`), of the mean held-out objectives with a failed task's f_time "
        "counted as a miss's (the episode's 200 steps): a collision ends an episode early and must not look quick. "
        "The last column plays a `checked_via` pick's network with its via points unchecked (`joint_via`): where it "
        "collides, the safety filter took another via point or kept the arm still.",
    ]
    return write_text(path, "\n".join(L) + "\n")


def main(argv: list[str] | None = None) -> int:
    cfg = tyro.cli(SceneBench, args=argv)
    try:
        runs = [load_run(r, "moea") for r in cfg.runs]
    except RunError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not runs or any(r.scene is None for r in runs):
        print("error: give runs trained in a scene (assistive-arm train --preset scene)", file=sys.stderr)
        return 2
    if any(r.heldout_tasks != runs[0].heldout_tasks or r.scene != runs[0].scene for r in runs):
        print("error: the runs must share their scene and held-out tasks (the same preset, other seeds)", file=sys.stderr)
        return 2
    empty = [str(r.path) for r in runs if not r.policies]
    if empty:
        print(f"error: no controller on the front of {', '.join(empty)}: nothing to judge", file=sys.stderr)
        return 2
    rs0 = runs[0]
    hard = straight_line_collides(rs0.heldout_tasks, rs0.spec, rs0.scene)
    planners, ref_ev, plan_s = reference(rs0, cfg.reference_steps, cfg.seconds, Path(cfg.out) / "scene_plans.pkl")
    rows = [judge(rs, ref_ev, hard) for rs in runs]
    Path(cfg.out).mkdir(parents=True, exist_ok=True)
    out = write_markdown(rows, planners, ref_ev, hard, plan_s, Path(cfg.out) / "scene.md")
    if cfg.docs:
        write_text(Path(cfg.docs), out.read_text())
    print(out.read_text())
    worst = min(p["success"] for r in rows for p in r["picks"].values())
    worst_hard = min(p["hard"] for r in rows for p in r["picks"].values())
    print(
        f"min_pick_success={worst:.4f} min_pick_success_line_collides={worst_hard:.4f} "
        f"max_pick_collisions={max(p['collisions'] for r in rows for p in r['picks'].values())} "
        f"reference_success={ref_ev.success_rate.min():.4f} reference_collisions={int(ref_ev.collision.sum())} "
        f"dominated_picks={sum(p['dominated'] for r in rows for p in r['picks'].values())} "
        f"hv_front_minus_reference={min(r['front_hv'] - r['reference_hv'] for r in rows):.4f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
