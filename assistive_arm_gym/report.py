"""The paper's figures (Figs. 7-13) for a training run or for one controller file.

    python -m assistive_arm_gym.report runs/paper                       # a run: writes runs/paper/figures/
    python -m assistive_arm_gym.report --controller glass.safetensors --task P1 P2 --out figs/
    python -m assistive_arm_gym.report --controller glass.safetensors --task P1 --goal 0.10 0.38 -0.36 --out figs/

Data and drawing are apart. The data functions (:func:`trajectory_data`, :func:`front_data`,
:func:`history_data`, :func:`animation_frames`, :func:`collect_run_data`) return plain numpy
arrays taken from the population evaluator's recorded rollout (float64) or from the run
directory's files; the figure functions take that data and return a
:class:`matplotlib.figure.Figure` on an Agg canvas. Nothing here touches ``pyplot``, so it
runs headless and from several threads at once.

Files written into ``figures/`` (the prefix is the paper's figure number, so a sorted listing
reads in the paper's order):

=============================  ==========================================================
``fig07_pareto_front.png``     front in 3-D (f_time, f_distance, f_stability), profile picks labelled
``fig07_pareto_projections``   the three 2-D projections of the same
``fig09_motion_P1.png``        arm at several instants, hand path, start and goal (Figs. 8-10)
``fig10_motion_P2.png``        the same on P2
``fig11_joint_angles.png``     θ1, θ2, θ3 against time, P1 and P2 overlaid
``fig12_hand_xyz.png``         hand x, y, z against time, P1 and P2 overlaid
``fig13_speed_accel.png``      hand speed and acceleration, one column per profile pick
``history_hypervolume.png``    hypervolume and front size per generation, per island and archive
``animation_P1.gif``           the balanced controller on P1, from the env's ``rgb_array`` frames
=============================  ==========================================================
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from . import core
from .arm import ArmSpec
from .controller import FFNN, FFNNArch, ControllerFileError, load_controller
from .evaluator import MAX_EPISODE_STEPS, rollout
from .render import draw_arm, setup_axes
from .tasks import PAPER_TASKS, Task, check_reachable, paper_task

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "ReportError",
    "RunData",
    "trajectory_data",
    "front_data",
    "history_data",
    "animation_frames",
    "collect_run_data",
    "pareto_front_figure",
    "pareto_projections_figure",
    "motion_figure",
    "joint_angles_figure",
    "hand_xyz_figure",
    "speed_accel_figure",
    "history_figure",
    "save_figure",
    "write_animation",
    "write_figures",
    "write_controller_figures",
    "embed_in_summary",
    "main",
]

log = logging.getLogger(__name__)

OBJECTIVE_LABELS = {"f_time": "f_time (steps)", "f_distance": "f_distance (m)", "f_stability": "f_stability (m/s)"}
PROFILE_STYLE = {  # marker, colour; profiles not listed get the fallback
    "glass_of_water": ("*", "tab:red"),
    "empty_bottle": ("s", "tab:purple"),
    "shortest_path": ("^", "tab:brown"),
    "balanced": ("D", "black"),
}
_FALLBACK_STYLE = ("P", "tab:olive")
TASK_STYLE = {"P1": ("tab:blue", "-"), "P2": ("tab:orange", "--")}
_EXTRA_COLOURS = ("tab:green", "tab:cyan", "tab:pink", "tab:gray")
ISLAND_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:cyan", "tab:pink", "tab:olive", "tab:gray")
MOTION_FILE = {"P1": "fig09_motion_P1.png", "P2": "fig10_motion_P2.png"}
FIGURE_NAMES = (
    "fig07_pareto_front.png",
    "fig07_pareto_projections.png",
    "fig09_motion_P1.png",
    "fig10_motion_P2.png",
    "fig11_joint_angles.png",
    "fig12_hand_xyz.png",
    "fig13_speed_accel.png",
    "history_hypervolume.png",
    "animation_P1.gif",
)
DPI = 110


class ReportError(ValueError):
    """The input cannot be reported on (missing run directory or file, bad task)."""


# ---------------------------------------------------------------------------------------------
# Data
# ---------------------------------------------------------------------------------------------


def trajectory_data(controller: FFNN, task: Task, spec: ArmSpec | None = None, cfg: core.ObjectiveConfig | None = None,
                    max_steps: int = MAX_EPISODE_STEPS) -> dict:
    """The plotted quantities of one rollout, from the evaluator's recorded float64 trajectory.

    Arrays have one row per instant ``t_k = k dt``, k = 0..n (n = steps taken):
    ``t`` (s), ``q`` (rad, θ1..θ3), ``hand`` (m), ``velocity`` (m/s, ``(hand_k - hand_{k-1}) / dt``,
    0 at the start: the arm starts at rest), ``speed = |velocity|`` (m/s) and
    ``accel = |velocity_k - velocity_{k-1}| / dt`` (m/s²), the same quantities the simulation
    core accumulates into f_distance and f_stability. Also ``goal``, ``start`` (m), ``steps``,
    ``reached``, ``final_distance`` (m) and ``objectives`` (f_time, f_distance, f_stability) of
    this task alone.
    """
    spec = spec or getattr(controller, "spec", None) or ArmSpec()
    cfg = cfg or core.ObjectiveConfig()
    ev, q, hand = rollout(controller, task, spec, cfg, max_steps)
    dt = spec.dt
    velocity = np.zeros_like(hand)
    velocity[1:] = np.diff(hand, axis=0) / dt
    accel = np.zeros(len(hand))
    accel[1:] = np.linalg.norm(np.diff(velocity, axis=0), axis=1) / dt
    return {
        "t": np.arange(len(hand)) * dt,
        "q": q,
        "hand": hand,
        "velocity": velocity,
        "speed": np.linalg.norm(velocity, axis=1),
        "accel": accel,
        "goal": np.asarray(task.goal, dtype=np.float64),
        "start": hand[0].copy(),
        "dt": dt,
        "steps": int(ev.trajectories.steps[0, 0]),
        "reached": bool(ev.success[0, 0]),
        "final_distance": float(ev.final_distance[0, 0]),
        "objectives": ev.per_task[0, 0].copy(),
    }


def _read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def front_data(run_dir: str | Path) -> dict:
    """The run's final front: ``ids``, ``F`` (n, 3) objectives, ``island``, ``generation``,
    ``picks`` {profile: row index into F} from ``selected.json``."""
    run = Path(run_dir)
    path = run / "front.csv"
    if not path.is_file():
        raise ReportError(f"{run}: no front.csv (is this a finished run directory?)")
    rows = _read_csv(path)
    F = np.array([[float(r[k]) for k in core.OBJECTIVE_NAMES] for r in rows], dtype=np.float64).reshape(-1, 3)
    ids = [r["id"] for r in rows]
    selected = json.loads((run / "selected.json").read_text()) if (run / "selected.json").is_file() else {}
    picks = {name: ids.index(sel["id"]) for name, sel in selected.items() if sel.get("id") in ids}
    return {
        "ids": ids,
        "F": F,
        "island": np.array([int(r.get("island", 0) or 0) for r in rows], dtype=int),
        "generation": np.array([int(r.get("generation", 0) or 0) for r in rows], dtype=int),
        "picks": picks,
    }


def history_data(run_dir: str | Path) -> dict | None:
    """``history.csv`` as float arrays by column name, plus ``n_islands``; ``None`` without history."""
    path = Path(run_dir) / "history.csv"
    if not path.is_file():
        return None
    rows = _read_csv(path)
    if not rows:
        return None
    cols = {}
    for k in rows[0]:
        try:
            cols[k] = np.array([float(r[k]) if r[k] not in ("", None) else np.nan for r in rows])
        except ValueError:  # a non-numeric column is not plotted
            continue
    n = 0
    while f"hv_island{n}" in cols:
        n += 1
    cols["n_islands"] = n
    return cols


def animation_frames(controller: FFNN, task: Task, spec: ArmSpec | None = None, cfg: core.ObjectiveConfig | None = None,
                     max_steps: int = MAX_EPISODE_STEPS, stride: int = 2, max_frames: int = 60) -> dict:
    """Roll the controller out in ``gymnasium.make("AssistiveArmReach-v0", render_mode="rgb_array")``
    and keep every ``stride``-th frame (a larger stride when needed to stay within
    ``max_frames``; the first and last instants are always kept).

    Returns ``frames`` (list of (H, W, 3) uint8), ``steps`` (the step index of each frame),
    ``hand`` (m, the env's hand position at each kept frame) and ``dt``.
    """
    import gymnasium as gym

    spec = spec or getattr(controller, "spec", None) or ArmSpec()
    cfg = cfg or core.ObjectiveConfig()
    # The evaluator tells how long the episode is, so the stride can be fixed before rendering.
    n = trajectory_data(controller, task, spec, cfg, max_steps)["steps"]
    stride = max(int(stride), math.ceil((n + 1) / max(max_frames - 1, 1)), 1)
    keep = set(range(0, n + 1, stride)) | {n}
    env = gym.make("AssistiveArmReach-v0", render_mode="rgb_array", obs_mode=controller.arch.obs_mode, spec=spec,
                   goal_tolerance=cfg.goal_tolerance, w_end=cfg.w_end, w_vc=cfg.w_vc, obs_scale=cfg.obs_scale,
                   max_episode_steps=max_steps, disable_env_checker=True)
    frames, steps, hands = [], [], []
    try:
        obs, info = env.reset(options={"task": task})
        k, ended = 0, False
        while True:
            if k in keep or ended:
                frames.append(env.render())
                steps.append(k)
                hands.append(info["hand"])
            if k >= n or ended:
                break
            obs, _, terminated, truncated, info = env.step(controller.act(obs))
            k += 1
            ended = terminated or truncated
    finally:
        env.close()
    return {"frames": frames, "steps": np.array(steps), "hand": np.array(hands).reshape(-1, 3), "dt": spec.dt}


@dataclass
class RunData:
    """Everything the run figures plot, read from a run directory (see :func:`collect_run_data`)."""

    run_dir: Path
    spec: ArmSpec
    objective: core.ObjectiveConfig
    arch: FFNNArch
    max_steps: int
    front: dict
    history: dict | None
    strategies: list
    island_sizes: list
    hv_normalisation: dict
    tasks: dict = field(default_factory=dict)
    """{"P1": Task, "P2": Task} built with the run's arm."""
    trajectories: dict = field(default_factory=dict)
    """{profile: {task name: trajectory_data(...)}} for every profile pick."""
    controllers: dict = field(default_factory=dict)
    """{profile: FFNN} loaded from ``controllers/<id>.safetensors``."""

    @property
    def empty(self) -> bool:
        return len(self.front["ids"]) == 0


def collect_run_data(run_dir: str | Path) -> RunData:
    """Read a finished run and roll out each profile pick on P1 and P2 (float64, recorded)."""
    run = Path(run_dir)
    if not run.is_dir():
        raise ReportError(f"{run}: no such run directory")
    if not (run / "config.json").is_file():
        raise ReportError(f"{run}: no config.json (is this a run directory written by training/moea_ffnn.py?)")
    config = json.loads((run / "config.json").read_text())
    spec = ArmSpec.from_dict(config["spec"]) if "spec" in config else ArmSpec()
    objective = core.ObjectiveConfig.from_dict(config.get("objective", {}))
    arch = FFNNArch(**config["arch"]) if "arch" in config else FFNNArch()
    train_cfg = config.get("config", {})
    max_steps = int(train_cfg.get("max_steps", MAX_EPISODE_STEPS))
    if (run / "front.csv").is_file():
        front = front_data(run)
    else:
        log.warning("%s: no front.csv yet (is the run still going?)", run)
        front = {"ids": [], "F": np.zeros((0, 3)), "island": np.zeros(0, int), "generation": np.zeros(0, int), "picks": {}}
    data = RunData(run_dir=run, spec=spec, objective=objective, arch=arch, max_steps=max_steps, front=front,
                   history=history_data(run), strategies=list(train_cfg.get("strategies", [])),
                   island_sizes=list(train_cfg.get("islands", [])), hv_normalisation=config.get("hv_normalisation", {}))
    data.tasks = {name: paper_task(name, spec) for name in PAPER_TASKS}
    for profile, row in front["picks"].items():
        path = run / "controllers" / f"{front['ids'][row]}.safetensors"
        if not path.is_file():
            log.warning("%s: controller file %s of profile %s is missing; skipped", run, path.name, profile)
            continue
        net = load_controller(path)
        data.controllers[profile] = net
        data.trajectories[profile] = {name: trajectory_data(net, task, spec, objective, max_steps) for name, task in data.tasks.items()}
    return data


# ---------------------------------------------------------------------------------------------
# Drawing
# ---------------------------------------------------------------------------------------------


def _figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path: str | Path) -> Path:
    """Write ``fig`` as PNG (Agg, no pyplot)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, format="png")
    return path


def _task_style(i: int, name: str) -> tuple[str, str]:
    return TASK_STYLE.get(name, (_EXTRA_COLOURS[i % len(_EXTRA_COLOURS)], (0, (1, 1)) if i % 2 else "-"))


def _pick_labels(picks: dict) -> dict[int, list[str]]:
    by_row: dict[int, list[str]] = {}
    for profile, row in picks.items():
        by_row.setdefault(row, []).append(profile)
    return by_row


def _scatter_front(ax, F: np.ndarray, island: np.ndarray, dims: tuple[int, ...], strategies=()) -> None:
    extra = {"depthshade": False} if len(dims) == 3 else {}
    for i in np.unique(island):
        sel = island == i
        name = f"island {i}" + (f" ({strategies[i]})" if i < len(strategies) else "")
        ax.scatter(*(F[sel, d] for d in dims), s=22, alpha=0.8, color=ISLAND_COLOURS[i % len(ISLAND_COLOURS)],
                   label=f"front, found on {name}", **extra)


def _scatter_picks(ax, F: np.ndarray, picks: dict, ids: list, dims: tuple[int, ...], text: bool) -> None:
    for profile, row in picks.items():
        marker, colour = PROFILE_STYLE.get(profile, _FALLBACK_STYLE)
        extra = {"depthshade": False} if len(dims) == 3 else {}
        ax.scatter(*(F[row, d] for d in dims), s=130, marker=marker, color=colour, edgecolor="white", linewidth=0.8,
                   zorder=5, label=f"{profile}: {ids[row]}", **extra)
    if text:
        for row, names in _pick_labels(picks).items():
            ax.text(*(F[row, d] for d in dims), "  " + ", ".join(names), fontsize=7, zorder=6)


def pareto_front_figure(front: dict, strategies=(), title: str = "") -> Figure:
    """Fig. 7: the front in objective space, coloured by the island that found each
    controller, with the profile picks marked and labelled."""
    fig = _figure(7.5, 6.2)
    ax = fig.add_subplot(projection="3d")
    ax.computed_zorder = False  # picks (zorder 5) stay on top of the front points
    F = front["F"]
    _scatter_front(ax, F, front["island"], (0, 1, 2), strategies)
    _scatter_picks(ax, F, front["picks"], front["ids"], (0, 1, 2), text=True)
    if len(F):  # stems down to the floor make depth readable
        span = np.ptp(F[:, 2]) or 1.0
        floor = F[:, 2].min() - 0.05 * span
        for x, y, z in F:
            ax.plot([x, x], [y, y], [floor, z], color="gray", lw=0.6, alpha=0.5, zorder=1)
        ax.set_zlim(floor, F[:, 2].max() + 0.05 * span)
    ax.set_xlabel(OBJECTIVE_LABELS["f_time"])
    ax.set_ylabel(OBJECTIVE_LABELS["f_distance"])
    ax.set_zlabel(OBJECTIVE_LABELS["f_stability"])
    ax.view_init(elev=22, azim=-50)
    ax.legend(loc="upper left", fontsize=7, bbox_to_anchor=(0.0, 1.0))
    ax.set_title(title or f"Pareto front: {len(F)} controllers (all minimised)", fontsize=10)
    return fig


def pareto_projections_figure(front: dict, strategies=(), title: str = "") -> Figure:
    """The three 2-D projections of the front, picks marked (labels in the legend)."""
    fig = _figure(13.0, 4.4)
    axes = fig.subplots(1, 3)
    F = front["F"]
    names = core.OBJECTIVE_NAMES
    for ax, (a, b) in zip(axes, ((0, 1), (0, 2), (1, 2))):
        _scatter_front(ax, F, front["island"], (a, b), strategies)
        _scatter_picks(ax, F, front["picks"], front["ids"], (a, b), text=False)
        ax.set_xlabel(OBJECTIVE_LABELS[names[a]])
        ax.set_ylabel(OBJECTIVE_LABELS[names[b]])
        ax.set_title(f"{names[b]} against {names[a]}", fontsize=10)
        ax.grid(alpha=0.3)
    axes[-1].legend(fontsize=7, loc="best")
    fig.suptitle(title or f"Pareto front, 2-D projections ({len(F)} controllers)", fontsize=11)
    return fig


def _fmt_point(p) -> str:
    return "(" + ", ".join(f"{v:.2f}" for v in p) + ") m"


def _outcome(d: dict) -> str:
    if d["reached"]:
        return f"reached in {d['steps']} steps ({d['steps'] * d['dt']:.2f} s)"
    return f"not reached: {d['final_distance'] * 100:.1f} cm short after {d['steps']} steps"


def motion_figure(d: dict, spec: ArmSpec, title: str = "", n_poses: int = 6) -> Figure:
    """Figs. 8-10: the arm at ``n_poses`` instants (light to dark as time runs), the hand
    path, the straight line, start and goal, in the shoulder frame."""
    from matplotlib import colormaps

    fig = _figure(6.6, 6.2)
    ax = fig.add_subplot(projection="3d")
    setup_axes(ax, spec)
    lo = np.array([ax.get_xlim()[0], ax.get_ylim()[0], ax.get_zlim()[0]])
    hi = np.array([ax.get_xlim()[1], ax.get_ylim()[1], ax.get_zlim()[1]])
    ax.set_box_aspect(hi - lo)  # equal scale on x, y, z: the arm keeps its shape
    q, hand = d["q"], d["hand"]
    idx = np.unique(np.linspace(0, len(q) - 1, min(n_poses, len(q))).round().astype(int))
    cmap = colormaps["viridis"]
    for j, k in enumerate(idx):
        frac = j / max(len(idx) - 1, 1)
        draw_arm(ax, q[k], spec, color=cmap(0.85 * (1 - frac)), alpha=0.35 + 0.65 * frac, label=f"arm at t = {d['t'][k]:.2f} s")
    ax.plot(hand[:, 0], hand[:, 1], hand[:, 2], color="tab:orange", lw=2, label="hand path")
    seg = np.vstack([d["start"], d["goal"]])
    ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color="gray", lw=1, ls=":", label="straight line")
    ax.scatter(*d["start"], color="tab:green", s=45, depthshade=False, label=f"start {_fmt_point(d['start'])}")
    ax.scatter(*d["goal"], color="tab:red", marker="*", s=140, depthshade=False, label=f"goal {_fmt_point(d['goal'])}")
    ax.view_init(elev=20, azim=-35)
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title((title + "\n" if title else "") + _outcome(d), fontsize=10)
    return fig


def _time_series(trajs: dict, key: str, labels: tuple[str, str, str], goal: bool, title: str, scale: float = 1.0):
    fig = _figure(13.0, 3.9)
    axes = fig.subplots(1, 3, sharex=True)
    for i, (name, d) in enumerate(trajs.items()):
        colour, ls = _task_style(i, name)
        for c, ax in enumerate(axes):
            ax.plot(d["t"], d[key][:, c] * scale, color=colour, ls=ls, lw=1.8, label=name)
            if goal:
                ax.axhline(d["goal"][c], color=colour, ls=":", lw=1, label=f"{name} goal")
    for ax, lab, letter in zip(axes, labels, "abc"):
        ax.set_xlabel("time (s)")
        ax.set_ylabel(lab)
        ax.set_title(f"({letter}) {lab.split(' (')[0]}", fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=11)
    return fig


def joint_angles_figure(trajs: dict, title: str = "") -> Figure:
    """Fig. 11: θ1 (shoulder), θ2 (upper arm), θ3 (lower arm) against time, one line per task."""
    return _time_series(trajs, "q", ("shoulder θ1 (rad)", "upper arm θ2 (rad)", "lower arm θ3 (rad)"), False,
                        title or "Joint angles, " + " and ".join(trajs))


def hand_xyz_figure(trajs: dict, title: str = "") -> Figure:
    """Fig. 12: hand x, y, z against time, one line per task, goals dotted."""
    return _time_series(trajs, "hand", ("hand x (m)", "hand y (m)", "hand z (m)"), True,
                        title or "Hand position, " + " and ".join(trajs))


def speed_accel_figure(columns: dict, title: str = "") -> Figure:
    """Fig. 13: hand speed (top) and acceleration (bottom) against time.

    ``columns`` is {column title: {task name: trajectory_data}}: one column per controller
    (profile pick), tasks overlaid. Rows share their y-axis so columns compare directly; the
    dot at the end of each speed line is the arrival speed (the stop after it is abrupt).
    """
    n = len(columns)
    fig = _figure(max(4.2 * n, 6.0), 6.4)
    axes = np.asarray(fig.subplots(2, n, sharex=True, sharey="row", squeeze=False))
    for c, (col_title, trajs) in enumerate(columns.items()):
        ax_v, ax_a = axes[0, c], axes[1, c]
        for i, (name, d) in enumerate(trajs.items()):
            colour, ls = _task_style(i, name)
            ax_v.plot(d["t"], d["speed"], color=colour, ls=ls, lw=1.8,
                      label=f"{name}: arrival {d['speed'][-1]:.2f} m/s" if d["reached"] else f"{name} (not reached)")
            if d["reached"]:
                ax_v.plot(d["t"][-1], d["speed"][-1], "o", color=colour, ms=6)
            ax_a.plot(d["t"], d["accel"], color=colour, ls=ls, lw=1.5,
                      label=f"{name}: Σ|a|·dt = {d['accel'].sum() * d['dt']:.2f} m/s")
        ax_v.set_title(col_title, fontsize=9)
        ax_a.set_xlabel("time (s)")
        for ax in (ax_v, ax_a):
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="upper right")
    axes[0, 0].set_ylabel("hand speed (m/s)")
    axes[1, 0].set_ylabel("hand acceleration (m/s²)")
    fig.suptitle(title or "Hand speed (a) and acceleration (b)", fontsize=11)
    return fig


def history_figure(history: dict, strategies=(), island_sizes=(), hv_normalisation: dict | None = None,
                   title: str = "") -> Figure:
    """Hypervolume and front size per generation: one line per island, the archive in black;
    grey verticals mark migrations."""
    fig = _figure(12.0, 4.2)
    ax_hv, ax_n = fig.subplots(1, 2, sharex=True)
    g = history["generation"]
    for i in range(history["n_islands"]):
        name = f"island {i}"
        extra = [s for s in ((strategies[i] if i < len(strategies) else ""),
                             (f"{island_sizes[i]} individuals" if i < len(island_sizes) else "")) if s]
        label = name + (f" ({', '.join(extra)})" if extra else "")
        colour = ISLAND_COLOURS[i % len(ISLAND_COLOURS)]
        ax_hv.plot(g, history[f"hv_island{i}"], color=colour, lw=1.5, label=label)
        ax_n.plot(g, history[f"front_island{i}"], color=colour, lw=1.5, label=label)
    ax_hv.plot(g, history["hypervolume"], color="black", lw=2.4, label="archive (all islands)")
    ax_n.plot(g, history["front_size"], color="black", lw=2.4, label="archive (all islands)")
    if "migrated" in history:
        for j, gm in enumerate(g[history["migrated"] > 0]):
            for ax in (ax_hv, ax_n):
                ax.axvline(gm, color="tab:gray", ls="--", lw=0.8, alpha=0.6, zorder=0, label="migration" if j == 0 else None)
    hv = hv_normalisation or {}
    note = ""
    if hv.get("scale"):
        note = f" (objectives / {hv['scale']}, ref point {hv.get('ref_point')})"
    ax_hv.set_ylabel("hypervolume (dimensionless)")
    ax_hv.set_title("Hypervolume of the feasible front" + note, fontsize=9)
    ax_n.set_ylabel("non-dominated feasible controllers (count)")
    ax_n.set_title("Front size", fontsize=10)
    for ax in (ax_hv, ax_n):
        ax.set_xlabel("generation")
        ax.grid(alpha=0.3)
    ax_hv.legend(fontsize=7, loc="lower right")
    fig.suptitle(title or "Search progress per generation", fontsize=11)
    return fig


def write_animation(frames: list, path: str | Path, frame_ms: float, size_px: int = 320, hold_ms: float = 1000) -> Path:
    """Write RGB ``frames`` as a looping GIF, resized to ``size_px`` wide; the last frame is held."""
    from PIL import Image

    if not frames:
        raise ValueError("no frames to animate")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images = []
    for f in frames:
        im = Image.fromarray(np.asarray(f, dtype=np.uint8))
        if im.width != size_px:
            im = im.resize((size_px, round(im.height * size_px / im.width)), Image.Resampling.LANCZOS)
        images.append(im.quantize(colors=128, method=Image.Quantize.FASTOCTREE))  # keeps the colours; ~2 kB a frame
    durations = [int(round(frame_ms))] * len(images)
    durations[-1] = int(round(max(frame_ms, hold_ms)))
    images[0].save(path, save_all=True, append_images=images[1:], duration=durations, loop=0, optimize=True, disposal=1)
    return path


# ---------------------------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------------------------


def _pick_title(profile: str, cid: str, d: dict) -> str:
    return f"{profile} ({cid})\non P1: {d['steps']} steps, f_stability {d['objectives'][2]:.2f} m/s"


def _trajectory_figures(trajs: dict, spec: ArmSpec, who: str, out: Path) -> list[Path]:
    """Motion (one per task), joint angles, hand xyz for one controller's trajectories."""
    paths = []
    for name, d in trajs.items():
        fig = motion_figure(d, spec, f"{who} on {name}")
        paths.append(save_figure(fig, out / MOTION_FILE.get(name, f"fig09_motion_{name}.png")))
    paths.append(save_figure(joint_angles_figure(trajs, f"Joint angles, {who}: " + " and ".join(trajs)), out / "fig11_joint_angles.png"))
    paths.append(save_figure(hand_xyz_figure(trajs, f"Hand position, {who}: " + " and ".join(trajs)), out / "fig12_hand_xyz.png"))
    return paths


def _gif(controller, task, spec, cfg, max_steps, path: Path) -> Path:
    a = animation_frames(controller, task, spec, cfg, max_steps)
    frame_ms = 1000 * a["dt"] * (a["steps"][1] - a["steps"][0]) if len(a["steps"]) > 1 else 100
    return write_animation(a["frames"], path, frame_ms)


def write_figures(run_dir: str | Path, out_dir: str | Path | None = None, animation: bool = True,
                  update_summary: bool = True) -> list[Path]:
    """Write every figure of a finished run into ``out_dir`` (default ``run_dir/figures``).

    Needs ``config.json``; with an empty front (no controller reached every training goal)
    only the history figure is written and the rest is skipped with a logged warning.
    Figures from an earlier report that cannot be drawn now are removed. If ``summary.md``
    exists and the figures go to ``run_dir/figures``, its "Figures" section is rewritten to
    embed them. Returns the written paths.
    """
    data = collect_run_data(run_dir)
    run = data.run_dir
    out = Path(out_dir) if out_dir is not None else run / "figures"
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    if data.history is not None:
        fig = history_figure(data.history, data.strategies, data.island_sizes, data.hv_normalisation,
                             f"Search progress, run {run.name}")
        paths.append(save_figure(fig, out / "history_hypervolume.png"))
    else:
        log.warning("%s: no history.csv; hypervolume figure skipped", run)
    if data.empty:
        log.warning("%s: the front is empty (no controller reached every training goal); only the history figure is "
                    "written, the front, motion, joint, hand, speed and animation figures are skipped", run)
    else:
        front = data.front
        paths.append(save_figure(pareto_front_figure(front, data.strategies, f"Pareto front of run {run.name}: "
                                                     f"{len(front['ids'])} controllers"), out / "fig07_pareto_front.png"))
        paths.append(save_figure(pareto_projections_figure(front, data.strategies), out / "fig07_pareto_projections.png"))
        ids = front["ids"]
        picks = {p: ids[r] for p, r in front["picks"].items() if p in data.trajectories}
        if "balanced" in data.trajectories:
            paths += _trajectory_figures(data.trajectories["balanced"], data.spec, f"balanced controller {picks['balanced']}", out)
        else:
            log.warning("%s: no balanced pick in selected.json; motion, joint and hand figures skipped", run)
        if data.trajectories:
            columns = {_pick_title(p, picks[p], data.trajectories[p]["P1"]): data.trajectories[p] for p in data.trajectories}
            paths.append(save_figure(speed_accel_figure(columns, "Hand speed (top) and acceleration (bottom) of each "
                                                        "profile pick, P1 and P2"), out / "fig13_speed_accel.png"))
            if animation and "balanced" in data.controllers:
                paths.append(_gif(data.controllers["balanced"], data.tasks["P1"], data.spec, data.objective, data.max_steps,
                                  out / "animation_P1.gif"))
    written = {p.name for p in paths}
    for name in FIGURE_NAMES:  # stale figures of an earlier report of this directory
        if name not in written and (out / name).exists() and not (name.endswith(".gif") and not animation):
            (out / name).unlink()
    if update_summary and out_dir is None:
        embed_in_summary(run)
    return paths


def embed_in_summary(run_dir: str | Path) -> Path | None:
    """Rewrite the "## Figures" section of ``summary.md`` to embed the PNGs and GIFs in ``figures/``."""
    run = Path(run_dir)
    summary = run / "summary.md"
    if not summary.is_file():
        return None
    text = summary.read_text()
    lines = text.splitlines()
    if "## Figures" in lines:
        start = lines.index("## Figures")
        end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
        lines = lines[:start] + lines[end:]
        while lines and not lines[-1].strip():
            lines.pop()
    summary.write_text("\n".join(lines + figures_section(run)) + "\n")
    return summary


def figures_section(run_dir: str | Path) -> list[str]:
    """The summary's "## Figures" lines embedding ``figures/``'s PNGs, then GIFs; none without figures."""
    fig_dir = Path(run_dir) / "figures"
    figs = (sorted(fig_dir.glob("*.png")) + sorted(fig_dir.glob("*.gif"))) if fig_dir.is_dir() else []
    return (["", "## Figures", ""] + [f"![{f.stem}](figures/{f.name})" for f in figs]) if figs else []


def write_controller_figures(controller_path: str | Path, tasks: dict, out_dir: str | Path, animation: bool = True,
                             cfg: core.ObjectiveConfig | None = None, max_steps: int = MAX_EPISODE_STEPS) -> list[Path]:
    """Motion, joint angles, hand xyz and speed/acceleration of one controller file on ``tasks``
    ({name: Task}); with ``animation`` a GIF on the first task. Returns the written paths."""
    net = load_controller(controller_path)
    spec = getattr(net, "spec", None) or ArmSpec()
    cfg = cfg or core.ObjectiveConfig()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    trajs = {name: trajectory_data(net, task, spec, cfg, max_steps) for name, task in tasks.items()}
    who = f"controller {Path(controller_path).stem}"
    paths = _trajectory_figures(trajs, spec, who, out)
    paths.append(save_figure(speed_accel_figure({who: trajs}, f"Hand speed (top) and acceleration (bottom), {who}"),
                             out / "fig13_speed_accel.png"))
    if animation:
        name, task = next(iter(tasks.items()))
        paths.append(_gif(net, task, spec, cfg, max_steps, out / f"animation_{name}.gif"))
    return paths


# ---------------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------------


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m assistive_arm_gym.report",
        description="Write the paper's figures (Figs. 7-13, hypervolume history, an animation) as PNG/GIF, "
                    "for a training run (into RUN_DIR/figures/) or for one controller file.",
    )
    p.add_argument("run_dir", nargs="?", help="a finished run directory (runs/<name>)")
    p.add_argument("--controller", metavar="FILE", help="a controller .safetensors file instead of a run")
    p.add_argument("--task", nargs="+", choices=PAPER_TASKS, default=None,
                   help="with --controller: paper task(s) of Table 3 to roll out (default: P1 P2)")
    p.add_argument("--goal", nargs=3, type=float, metavar=("X", "Y", "Z"),
                   help="with --controller: replace the task's goal by this hand position, m (one --task only)")
    p.add_argument("--out", metavar="DIR", help="where to write (default: RUN_DIR/figures, or FILE's name + _figures)")
    p.add_argument("--no-animation", action="store_true", help="skip the GIF (the slowest figure)")
    return p


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="report: %(message)s", stream=sys.stderr)  # no-op if configured
    if (args.run_dir is None) == (args.controller is None):
        parser.print_usage(sys.stderr)
        print("error: give either a RUN_DIR or --controller FILE", file=sys.stderr)
        return 2
    try:
        if args.run_dir is not None:
            if args.task or args.goal:
                raise ReportError("--task and --goal go with --controller; a run is reported on P1 and P2")
            paths = write_figures(args.run_dir, args.out, animation=not args.no_animation)
            front_file = Path(args.run_dir) / "front.csv"
            empty = not front_file.is_file() or not front_data(args.run_dir)["ids"]
        else:
            names = args.task or list(PAPER_TASKS)
            if args.goal is not None and len(names) != 1:
                raise ReportError("--goal replaces one task's goal: give exactly one --task with it")
            net_spec = load_controller(args.controller).spec
            tasks = {}
            for name in names:
                task = paper_task(name, net_spec)
                if args.goal is not None:
                    goal = check_reachable(np.array(args.goal), net_spec, "--goal")
                    task = Task(task.start_q, tuple(goal.tolist()), f"{name} start, custom goal")
                    name = "custom"
                tasks[name] = task
            out = args.out or str(Path(args.controller).with_suffix("")) + "_figures"
            paths = write_controller_figures(args.controller, tasks, out, animation=not args.no_animation)
            empty = False
    except (ReportError, ControllerFileError, ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for p in paths:
        print(p)
    if empty:
        print(f"error: {args.run_dir}: no controller on the front (empty or missing front.csv), nothing to plot "
              "but the search history", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
