"""The simulation core: one batched step over N lanes and the paper's three objectives.

This is the only implementation of the arm's step, its termination and its objectives.
The single environment is a batch of one, the vector environment a batch of N, and the
population evaluator a batch of P controllers x K tasks.

The objectives' per-step terms are defined in [`assistive_arm_gym.sim.objectives`][], the action
modes in [`assistive_arm_gym.sim.actions`][], the lanes' state in [`assistive_arm_gym.sim.lanes`][].
The environment's reward is the negated vector ``-(time_t, distance_t, stability_t)``. Lanes
whose hand came within ``goal_tolerance`` of the goal are done: they stop changing and
contribute zero from then on, so their objectives stay frozen.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from assistive_arm_gym.sim.actions import check_action_mode, joint_increments, joint_limits, latched
from assistive_arm_gym.sim.arm import ArmSpec, hand_components
from assistive_arm_gym.sim.field import FIELD_MIN_LANES, SLACK, field_for, has_field, levers, refine
from assistive_arm_gym.sim.lanes import Lanes
from assistive_arm_gym.sim.objectives import ObjectiveConfig
from assistive_arm_gym.sim.scene import Scene
from assistive_arm_gym.sim.tasks import Workspace

__all__ = [
    "MAX_EPISODE_STEPS",
    "OBS_MODES",
    "OBS_SCALE",
    "VEL_SCALE",
    "LINE_SCALE",
    "ReachConfig",
    "obs_dim",
    "observe",
    "step",
    "step_components",
]

MAX_EPISODE_STEPS = 200
"""Steps before truncation (10 s at 50 ms): the env's ``register(max_episode_steps=...)``, the
vector envs and the evaluators all use this value."""
OBS_MODES = ("paper", "joints", "motion", "motion_joints", "joints_line")
"""``"paper"``: (goal - hand) / OBS_SCALE (3 values, the paper's controller input);
``"joints"``: that, sin q, cos q, hand / OBS_SCALE (12); ``"motion"``: (goal - hand) /
OBS_SCALE, the hand's velocity / VEL_SCALE and the previous action (9: what a controller
needs to start and stop gently, and what makes the reward Markov); ``"motion_joints"``:
``"motion"`` plus sin q, cos q (15); ``"joints_line"``: ``"joints"`` plus what the straight line in
joint space from the start to the goal meets in the scene ([`line_features`][assistive_arm_gym.sim.lanes.line_features]:
its least clearance / LINE_SCALE, clipped to [-1, 1], where along it, the hand there / OBS_SCALE; 17)."""
OBS_SCALE = 0.1
"""Observations divide positions by this, m (so 10 cm reads as 1.0). A constant of the
observation modes, not a setting: a controller trained on one scale only works on it."""
LINE_SCALE = 0.01
"""The ``"joints_line"`` observation divides a straight line's least clearance by this, m, and clips it to [-1, 1]:
the millimetres between touching and not touching are what a controller needs to tell apart (a weight of 4 turns
±2.5 mm into a whole tanh swing)."""
VEL_SCALE = 0.5
"""Observations divide the hand's velocity by this, m/s."""


@dataclass(frozen=True)
class ReachConfig:
    """One reaching problem as an environment sees it: the arm, the objectives, the observation
    mode and where resets draw tasks. Every env over the core is built from one of these."""

    obs_mode: str = "paper"
    """One of [`OBS_MODES`][]: ``"paper"`` (goal - hand, 3 values), ``"joints"`` (12), ``"motion"`` (9),
    ``"motion_joints"`` (15)."""
    action_mode: str = "joint"
    """One of `ACTION_MODES`: ``"joint"`` (increments, the paper's), ``"hand_velocity"``,
    ``"hand_acceleration"``."""
    spec: ArmSpec = field(default_factory=ArmSpec)
    """The arm."""
    objective: ObjectiveConfig = field(default_factory=ObjectiveConfig)
    """Goal tolerance and the weights of eq. 7."""
    workspace: Workspace | None = None
    """Where resets without options sample start and goal (``None``: the arm's, [`Workspace.for_arm`][])."""
    scene: Scene | None = None
    """Boxes the arm must not touch (``None``: free space, the paper's); touching one ends the episode, failed."""

    def __post_init__(self) -> None:
        obs_dim(self.obs_mode)
        check_action_mode(self.action_mode)
        for name, kind in (("spec", ArmSpec), ("objective", ObjectiveConfig), ("workspace", Workspace), ("scene", Scene)):
            if not isinstance(getattr(self, name), kind) and not (name in ("workspace", "scene") and getattr(self, name) is None):
                raise ValueError(f"{name} must be a {kind.__name__}, got {type(getattr(self, name)).__name__}")

    @property
    def task_workspace(self) -> Workspace:
        """The workspace resets sample from: ``workspace``, else the arm's."""
        return self.workspace if self.workspace is not None else Workspace.for_arm(self.spec)

    @classmethod
    def build(cls, config: ReachConfig | None = None, **overrides: Any) -> ReachConfig:
        """``config`` (default: the paper's problem) with fields replaced by keyword.

        Keywords are this class's fields or [`ObjectiveConfig`][]'s (``goal_tolerance``,
        ``w_end``, ...); ``None`` for ``spec``, ``objective`` or ``workspace`` keeps the default.
        This is what the env constructors (and so ``gymnasium.make`` keywords) accept.
        """
        base = config if config is not None else cls()
        if not isinstance(base, ReachConfig):
            raise ValueError(f"config must be a ReachConfig, got {type(base).__name__}")
        own = {f.name for f in fields(cls)}
        objective_keys = {f.name for f in fields(ObjectiveConfig)}
        unknown = sorted(set(overrides) - own - objective_keys)
        if unknown:
            known = sorted(own | objective_keys)
            hints = [
                f"{k!r} (did you mean {m[0]!r}?)" if (m := difflib.get_close_matches(k, known, 1)) else repr(k) for k in unknown
            ]
            raise TypeError(f"unknown argument(s) {', '.join(hints)}; known: {', '.join(known)}")
        mine = {k: v for k, v in overrides.items() if k in own and not (v is None and k in ("spec", "objective", "workspace"))}
        objective = {k: v for k, v in overrides.items() if k in objective_keys}
        if objective:
            mine["objective"] = replace(mine.get("objective", base.objective), **objective)
        return replace(base, **mine) if mine else base


_OBS_DIMS = {"paper": 3, "joints": 12, "motion": 9, "motion_joints": 15, "joints_line": 17}


def obs_dim(mode: str) -> int:
    """Observation size of ``mode`` (see [`OBS_MODES`][])."""
    if not isinstance(mode, str) or mode not in _OBS_DIMS:
        raise ValueError(f"observation mode must be one of {OBS_MODES}, got {mode!r}")
    return _OBS_DIMS[mode]


def observe(lanes: Lanes, mode: str = "paper", spec: ArmSpec | None = None) -> np.ndarray:
    """Observations (N, obs_dim) in the lanes' dtype: ``(goal - hand) / OBS_SCALE`` first
    (``spec`` gives the control period the ``"motion"`` modes turn steps into velocities with)."""
    err = (lanes.goal - lanes.hand) * (1.0 / OBS_SCALE)
    if mode == "paper":
        return err.T
    if mode in ("joints", "joints_line"):
        parts = [err, np.sin(lanes.q), np.cos(lanes.q), lanes.hand * (1.0 / OBS_SCALE)]
        if mode == "joints_line":
            line = lanes.line
            parts += [np.clip(line[:1] * (1.0 / LINE_SCALE), -1.0, 1.0), line[1:2], line[2:5] * (1.0 / OBS_SCALE)]
        return np.concatenate(parts).T
    if mode in ("motion", "motion_joints"):
        vel = lanes.delta * (1.0 / (VEL_SCALE * (spec or ArmSpec()).dt))
        parts = [err, vel, lanes.action] + ([np.sin(lanes.q), np.cos(lanes.q)] if mode == "motion_joints" else [])
        return np.concatenate(parts).T
    raise ValueError(f"observation mode must be one of {OBS_MODES}, got {mode!r}")


def step(
    lanes: Lanes,
    action: np.ndarray,
    spec: ArmSpec,
    cfg: ObjectiveConfig | None = None,
    action_mode: str | np.ndarray = "joint",
    scene: Scene | None = None,
) -> np.ndarray:
    """Advance every lane one control period, in place; returns the reward (3, N), float64.

    ``action`` (N, 3) is clipped to [-1, 1] and turned into joint increments by
    ``action_mode`` (see the module docstring), at most ``spec.max_step`` per joint; the joint
    limits are enforced by clipping the angles. ``lanes.done`` marks terminated lanes; done
    lanes do not move and earn zero. With a ``scene``, every lane's clearance is computed after
    the move; a lane that touches a box is collided and done (a failure: [`Lanes.reached`][]).
    """
    cfg = cfg or ObjectiveConfig()
    act = np.asarray(action, dtype=np.float64)
    if act.ndim != 2 or act.shape[1] != 3 or act.shape[0] != len(lanes):
        raise ValueError(f"action must have shape ({len(lanes)}, 3), got {act.shape}")
    return -step_components(lanes, act.T.astype(lanes.q.dtype), spec, cfg, action_mode, scene)


def step_components(
    lanes: Lanes,
    act: np.ndarray,
    spec: ArmSpec,
    cfg: ObjectiveConfig,
    action_mode: str | np.ndarray = "joint",
    scene: Scene | None = None,
) -> np.ndarray:
    """[`step`][] with a component-major action (3, N), unchecked; returns the costs (3, N).

    Costs are the per-step objective terms (the reward negated), in the lanes' dtype.
    """
    frozen = lanes.done.any()
    dtype = lanes.q.dtype
    lim = joint_limits(spec, dtype)[0]
    u = np.clip(act, -1.0, 1.0)
    dq, generator = joint_increments(lanes, u, spec, action_mode, scene)
    fixed = latched(lanes, action_mode)
    if fixed is not None:  # a primitive's action is its first one
        u = np.where(fixed, lanes.action, u)
    if frozen:
        active = ~lanes.done
        dq *= active
    q = np.add(lanes.q, dq, out=dq)
    np.clip(q, lim[:, :1], lim[:, 1:], out=q)
    old_q = lanes.q
    hand = hand_components(q, spec)
    # Three vectors at once: the step, its change (acceleration x dt^2) and the goal error.
    vec = np.empty((3,) + hand.shape, dtype=dtype)
    np.subtract(hand, lanes.hand, out=vec[0])
    np.subtract(vec[0], lanes.delta, out=vec[1])
    np.subtract(lanes.goal, hand, out=vec[2])
    norms = np.sqrt(np.square(vec).sum(axis=1))
    step_len, jerk, dist = norms[0], norms[1], norms[2]
    delta = vec[0]
    inv_dt = 1.0 / spec.dt
    speed = step_len * inv_dt
    dspeed = speed - lanes.speed

    cost = np.empty((3, len(lanes)), dtype=dtype)
    cost[0] = 1.0
    np.subtract(step_len, lanes.dist, out=cost[1])
    cost[1] += dist
    # >= 0 by the triangle inequality; rounding gives -1e-17 when the hand lands on the goal.
    np.maximum(cost[1], 0.0, out=cost[1])
    smooth = cfg.stability == "smooth"
    if smooth:
        # a_t = (δ_t - δ_{t-1}) / dt², |j_t|² dt = |a_t - a_{t-1}|² / dt; running root and maximum telescoped.
        accel = vec[1] * (inv_dt * inv_dt)
        jerk_sq = lanes.jerk_sq + np.square(accel - lanes.accel).sum(axis=0) * inv_dt
        peak = np.maximum(lanes.peak, jerk * (inv_dt * inv_dt))
        np.subtract(np.sqrt(jerk_sq), np.sqrt(lanes.jerk_sq), out=cost[2])
        cost[2] *= cfg.w_jerk
        cost[2] += cfg.w_peak * (peak - lanes.peak)
        cost[2] += cfg.w_end * dspeed
    else:
        trend = (dspeed > cfg.speed_eps).view(np.int8) - (dspeed < -cfg.speed_eps).view(np.int8)
        flips = (trend * lanes.trend) < 0
        np.multiply(jerk, inv_dt, out=cost[2])
        cost[2] += cfg.w_end * dspeed
        if cfg.w_vc:
            cost[2] += np.multiply(flips, cfg.w_vc, dtype=dtype)
        trend = np.where(trend != 0, trend, lanes.trend)
    if frozen:
        cost *= active
        delta = np.where(active, delta, lanes.delta)
        speed = np.where(active, speed, lanes.speed)
        u = np.where(active, u, lanes.action)
        if generator is not None:
            previous = (lanes.ref_vel, lanes.ref_acc, lanes.clock, lanes.timing, lanes.plan)
            generator = tuple(np.where(active, new, old) for new, old in zip(generator, previous))
        if smooth:
            accel = np.where(active, accel, lanes.accel)
            jerk_sq = np.where(active, jerk_sq, lanes.jerk_sq)
            peak = np.where(active, peak, lanes.peak)
        else:
            trend = np.where(active, trend, lanes.trend)
        lanes.steps += active
    else:
        lanes.steps += 1
    lanes.q, lanes.hand, lanes.delta, lanes.speed, lanes.dist, lanes.action = q, hand, delta, speed, dist, u
    if generator is not None:
        lanes.ref_vel, lanes.ref_acc, lanes.clock, lanes.timing, lanes.plan = generator
    if smooth:
        lanes.accel, lanes.jerk_sq, lanes.peak = accel, jerk_sq, peak
    else:
        lanes.trend = trend
    lanes.objectives += cost
    if scene is not None:
        _collide(lanes, q, old_q, spec, scene, active if frozen else None)
    lanes.done |= dist <= cfg.goal_tolerance
    return cost


def _collide(lanes: Lanes, q: np.ndarray, old_q: np.ndarray, spec: ArmSpec, scene: Scene, active: np.ndarray | None) -> None:
    """Update the lanes' clearance after the move ``old_q`` -> ``q`` (3, N); a lane that touches a box is
    collided and done. ``active``: the lanes not done before the step (``None``: every lane).

    Each part group's last clearance, less how far the move can have brought it closer (its Lipschitz
    constants times the joints' turns), is still a lower bound. Only lanes where one of those falls to
    zero are looked up again in the scene's field (with [`FIELD_MIN_LANES`][] lanes or more, or once it
    is built), and only those where a group is still at zero or less are computed exactly
    ([`refine`][assistive_arm_gym.sim.field.refine]); without the field every such lane is. One compiled
    call (``sim._field_kernels.carry``) does all but the exact part. So every collision is decided
    exactly, and a lane's clearance is never above the truth."""
    from assistive_arm_gym.sim._field_kernels import carry  # compiled with numba: imported on first use

    lever = levers(spec)
    old = lanes.group_clearance
    if old.shape[0] != len(lever):  # lanes started without the scene: nothing carried
        old = np.full((len(lever), len(lanes)), -np.inf, q.dtype)
    use_field = len(lanes) >= FIELD_MIN_LANES or has_field(spec, scene)
    tables = field_for(spec, scene).tables if use_field else _NO_FIELD
    carried = np.empty(old.shape, q.dtype)
    every = np.ones(len(lanes), bool) if active is None else active
    q, old_q = np.ascontiguousarray(q), np.ascontiguousarray(old_q)
    need = carry(q, old_q, old, lever, every, _ROUNDING, use_field, *tables, SLACK, carried)
    todo = np.flatnonzero(need)
    if len(todo):  # the exact clearance where no bound is above zero (every group, without the field)
        sub = carried.take(todo, axis=1) if use_field else np.full((len(lever), len(todo)), -np.inf, q.dtype)
        refine(sub, q.take(todo, axis=1), spec, scene)
        carried[:, todo] = sub
    lanes.group_clearance = carried
    clear = carried.min(axis=0)
    hit = clear <= 0
    if active is not None:
        hit &= active
        clear = np.where(active, clear, lanes.clearance)
    lanes.clearance = clear
    lanes.collided |= hit
    lanes.done |= hit


_ROUNDING = 1e-6
"""Taken off a carried bound at every step, m: what float32 rounding of the stored bound could add, with room."""
_NONE, _NO_ROWS = np.zeros(0, np.int64), np.zeros((0, 3))
_NO_FIELD = (_NONE, _NO_ROWS, _NO_ROWS, _NO_ROWS, _NO_ROWS, _NO_ROWS.astype(np.int64), _NONE, np.zeros(0, np.float32))
"""The tables of no field: a step in a scene without one computes every stale lane exactly."""
