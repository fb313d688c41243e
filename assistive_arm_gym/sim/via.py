"""Via motions and their safety filter: the quadratic Bézier in joint space of the ``"joint_via"``
and ``"checked_via"`` action modes, its minimum-jerk timing, and the proof that a path stays clear
of a scene ([`path_is_clear`][]), with the fallback candidates of ``"checked_via"``."""

from __future__ import annotations

import threading
from collections import OrderedDict

import numpy as np

from assistive_arm_gym.sim.arm import ArmSpec
from assistive_arm_gym.sim.field import SLACK, ClearanceField, exact_group_clearance, field_for, levers, refine
from assistive_arm_gym.sim.minimum_jerk import minimum_jerk_s
from assistive_arm_gym.sim.scene import Scene

__all__ = [
    "VIA_RANGE",
    "VIA_SPEED_SHARE",
    "VIA_CANDIDATES",
    "CHECK_POINTS",
    "CHECK_HALVINGS",
    "via_plan",
    "bezier_q",
    "bezier_rate",
    "bezier",
    "path_is_clear",
    "free_candidates",
    "checked_via_plan",
    "via_point",
]

VIA_RANGE = np.array([0.75, 1.5, 2.0])
"""How far from the joint-space midpoint an action of ±1 puts a ``"joint_via"`` motion's via point, rad per joint."""

VIA_SPEED_SHARE = 0.8
"""The share of each joint's speed limit a ``"joint_via"`` motion's timing keeps within."""
_VIA_SAMPLES = 33

VIA_CANDIDATES = np.stack(np.meshgrid(*[np.linspace(-1.0, 1.0, 5)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
"""The actions (125, 3) a ``"checked_via"`` motion falls back on, nearest to the network's first."""

CHECK_POINTS = 3
"""Points along a ``"checked_via"`` motion's path at which its clearance is computed first (evenly in the
Bézier's parameter: the ends and the middle); [`path_is_clear`][] halves the stretches between them
where it needs to."""

CHECK_HALVINGS = 11
"""How many times [`path_is_clear`][] may halve a stretch of path it cannot yet prove clear."""


def via_plan(q0: np.ndarray, qg: np.ndarray, u: np.ndarray, spec: ArmSpec) -> tuple[np.ndarray, np.ndarray]:
    """A ``"joint_via"`` motion from angles ``q0`` (3, N) to ``qg`` (3, N) for actions ``u`` (3, N): its
    plan (9, N), the Bézier's start, control point and end, and its duration (N,), s."""
    lim = spec.qlim
    mid = 0.5 * (q0 + qg)
    via = np.clip(mid + u.astype(np.float64) * VIA_RANGE[:, None], lim[:, :1], lim[:, 1:])
    ctrl = 2.0 * via - mid  # the quadratic Bézier q0 -> ctrl -> qg passes through via at its middle
    plan = np.concatenate([q0, ctrl, qg])
    # joint speed over the duration T: |dq/ds| ds/dτ / T, sampled along the profile (dq/ds is linear in s)
    tau = np.linspace(0.0, 1.0, _VIA_SAMPLES)[:, None, None]
    rate = bezier_rate(plan, minimum_jerk_s(tau)) * (30.0 * tau**2 * (1.0 - tau) ** 2)
    # the fastest sample of each joint, then the slowest joint (division by a positive speed keeps the order)
    duration = (rate.max(axis=0) / (VIA_SPEED_SHARE * spec.joint_speeds[:, None])).max(axis=0)
    return plan, np.maximum(duration, spec.dt)


def bezier_q(plan: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Angles (3, M) of ``"joint_via"`` plans (9, M) at Bézier parameters ``s`` (broadcast against (3, M))."""
    return (1.0 - s) ** 2 * plan[0:3] + 2.0 * (1.0 - s) * s * plan[3:6] + s * s * plan[6:9]


def bezier_rate(plan: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``|dq/ds|`` (3, M) of ``"joint_via"`` plans (9, M) at Bézier parameters ``s``: linear in ``s``."""
    return np.abs(2.0 * (1.0 - s) * (plan[3:6] - plan[0:3]) + 2.0 * s * (plan[6:9] - plan[3:6]))


def bezier(plan: np.ndarray, s: np.ndarray, spec: ArmSpec) -> tuple[np.ndarray, np.ndarray]:
    """Angles (3, M) of ``"joint_via"`` plans (9, M) at Bézier parameters ``s`` (M,), joint limits applied,
    and ``|dq/ds|`` there (3, M): the points [`path_is_clear`][] checks, by the same compiled loop (bit for bit
    [`bezier_q`][] clipped and [`bezier_rate`][])."""
    from assistive_arm_gym.sim._via_kernels import points  # compiled: imported on first use

    m = plan.shape[1]
    q, rate = np.empty((3, m)), np.empty((3, m))
    points(np.ascontiguousarray(plan, np.float64), np.arange(m), np.ascontiguousarray(s, np.float64),
           np.ascontiguousarray(spec.qlim[:, 0]), np.ascontiguousarray(spec.qlim[:, 1]), np.eye(3), q, rate)  # fmt: skip
    return q, rate


def path_is_clear(plan: np.ndarray, spec: ArmSpec, scene: Scene) -> np.ndarray:
    """Whether the arm stays clear of ``scene`` all along ``"joint_via"`` plans (9, N), joint limits applied
    (N,): a proof, not a sample.

    Each part group's clearance is bounded from below by the scene's field
    ([`bounds`][ClearanceField.bounds]) at [`CHECK_POINTS`][] points. Between
    two neighbours with clearances ``c_a``, ``c_b`` no point of a group moves farther than ``δ`` (each
    joint's turn, bounded by ``|dq/ds|`` at the ends since it is linear in ``s``, times the group's
    Lipschitz constants), so the group's clearance there is at least ``(c_a + c_b - δ) / 2``. A stretch
    where that is not positive for some group has its ends computed exactly if that could prove it (a
    bound lies at most the field's width below the truth), else it is halved, up to
    [`CHECK_HALVINGS`][] times; one still unproven counts as not clear. A point whose bound is zero or
    less is computed exactly at once: one that touches ends its path's proof (not clear). Groups apart:
    the shoulder, which no joint moves, never needs a halving. Neighbouring stretches share their point,
    so no point is computed exactly twice; a plan with a NaN or infinite entry is not clear."""
    from assistive_arm_gym.sim._via_kernels import ends_to_solve, points, split  # compiled: imported on first use

    n, m = plan.shape[1], CHECK_POINTS
    plan = np.ascontiguousarray(plan, np.float64)
    lever = np.ascontiguousarray(levers(spec))  # (G, 3)
    lo, hi = (np.ascontiguousarray(spec.qlim[:, k]) for k in (0, 1))
    field = field_for(spec, scene)
    width = np.array([grp.width for grp in field.groups]) + SLACK
    clear = np.isfinite(plan).all(axis=0)  # a NaN bound would prove anything

    def at(pts: np.ndarray | slice) -> tuple[np.ndarray, np.ndarray]:  # the points' angles (3, M), speed bounds (G, M)
        q, speed = np.empty((3, len(lane[pts]))), np.empty((len(lever), len(lane[pts])))
        points(plan, lane[pts], s[pts], lo, hi, lever, q, speed)
        return q, speed

    def add(new: slice) -> None:  # the new points' speed bounds and bounds (exact where one is zero or less)
        q, speed = at(new)
        bound, exact = _bounded(field, q, spec, scene)
        c[new], r[new], x[new], need[new] = bound.T, speed.T, exact.T, False
        clear[lane[new][(bound <= 0.0).any(axis=0)]] = False  # a point that touches: not clear

    used = m * n  # the first points: CHECK_POINTS on each plan, point-major; stretches between neighbours
    lane, s, c, r, x, need = _pool(len(lever), used, 0)
    lane[:used], s[:used] = np.tile(np.arange(n), m), np.repeat(np.linspace(0.0, 1.0, m), n)
    add(slice(0, used))
    a = np.arange((m - 1) * n)
    b = a + n
    for halving in range(CHECK_HALVINGS + 1):
        pts = ends_to_solve(a, b, lane, s, c, r, x, width, clear, need)  # exact ends where they could close a stretch
        if len(pts):
            rows = np.flatnonzero(need[pts].any(axis=0))
            c[np.ix_(pts, rows)] = exact_group_clearance(at(pts)[0], spec, scene, rows).T
            x[np.ix_(pts, rows)], need[pts] = True, False
            clear[lane[pts[(c[np.ix_(pts, rows)] <= 0.0).any(axis=1)]]] = False  # an end that touches: not clear
        lane, s, c, r, x, need = _pool(len(lever), used + len(a), used)
        out_a, out_b = np.empty(2 * len(a), np.int64), np.empty(2 * len(a), np.int64)
        k = split(a, b, lane, s, c, r, clear, used, out_a, out_b)  # the stretches still unproven, halved
        if not k:
            break
        if halving == CHECK_HALVINGS:
            clear[lane[used : used + k]] = False  # still unproven after the last halving
            break
        add(slice(used, used + k))
        used, a, b = used + k, out_a[: 2 * k], out_b[: 2 * k]
    return clear


_POOL = threading.local()


def _pool(g: int, size: int, keep: int) -> list[np.ndarray]:
    """[`path_is_clear`][]'s points (see ``sim._via_kernels``): ``lane``, ``s`` (P,), ``c``, ``r``, ``x``, ``need``
    (P, G), with room for ``size`` points, the first ``keep`` as they were. Kept for the next call, one set per
    thread: fresh arrays would cost a page fault every 4 KiB, more than the proof's loops."""
    have = getattr(_POOL, "arrays", None)
    if have is None or have[2].shape[1] != g or len(have[0]) < size:
        cap = max(size, int(1.5 * (len(have[0]) if have else 0)), 4096)
        new = [np.empty(cap, np.int64), np.empty(cap), np.empty((cap, g)), np.empty((cap, g)),
               np.empty((cap, g), bool), np.zeros((cap, g), bool)]  # fmt: skip
        if have is not None and keep:
            for old, fresh in zip(have, new, strict=True):
                fresh[:keep] = old[:keep]
        _POOL.arrays = have = new
    return have


def _bounded(field: ClearanceField, q: np.ndarray, spec: ArmSpec, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """The field's bounds at poses ``q`` (3, M), exact where one is zero or less (a collision is found at
    once), and which entries are exact (G, M)."""
    c = field.bounds(q)
    return c, refine(c, q, spec, scene)


_FREE: OrderedDict[tuple[ArmSpec, Scene], OrderedDict[bytes, np.ndarray]] = OrderedDict()
_FREE_SIZE = 8192
_FREE_PLACES = 8


def free_candidates(q0: np.ndarray, qg: np.ndarray, spec: ArmSpec, scene: Scene) -> np.ndarray:
    """Which of [`VIA_CANDIDATES`][] give a clear path ([`path_is_clear`][]) from ``q0`` (3, N) to
    ``qg`` (3, N), (N, candidates). A pure function of the motion's ends, remembered for the last
    8,192 of them in each of the last 8 arm-and-scene pairs: a search evaluates the same training tasks
    generation after generation."""
    ends = np.ascontiguousarray(np.vstack([q0, qg]).T)  # (N, 6)
    memo = _FREE.pop((spec, scene), None) or OrderedDict()  # the arm and scene hashed once a call, not once a row
    _FREE[(spec, scene)] = memo
    while len(_FREE) > _FREE_PLACES:
        _FREE.popitem(last=False)
    # each distinct motion once (by its bytes): a generation asks for the same few for every controller
    rows_as_bytes = ends.view(np.dtype((np.void, ends.itemsize * ends.shape[1]))).ravel()
    _, first, inverse = np.unique(rows_as_bytes, return_index=True, return_inverse=True)
    keys = [ends[i].tobytes() for i in first]
    rows = {k: memo[k] for k in keys if k in memo}
    new = {k: i for k, i in zip(keys, first, strict=True) if k not in rows}
    if new:
        idx = np.fromiter(new.values(), dtype=np.intp)
        m = len(VIA_CANDIDATES)
        lanes = np.repeat(idx, m)
        p, _ = via_plan(q0[:, lanes], qg[:, lanes], np.tile(VIA_CANDIDATES.T, (1, idx.size)), spec)
        rows.update(zip(new, path_is_clear(p, spec, scene).reshape(-1, m)))
        memo.update((k, rows[k]) for k in new)
        while len(memo) > _FREE_SIZE:
            memo.popitem(last=False)
    return np.array([rows[k] for k in keys]).reshape(len(keys), len(VIA_CANDIDATES))[inverse]


def checked_via_plan(
    q0: np.ndarray, qg: np.ndarray, u: np.ndarray, spec: ArmSpec, scene: Scene | None
) -> tuple[np.ndarray, np.ndarray]:
    """[`via_plan`][] with the ``"checked_via"`` safety filter: where [`path_is_clear`][] cannot prove
    the network's path clear, the nearest clear one of [`VIA_CANDIDATES`][] (distance to ``u``), or
    no motion at all where none is."""
    plan, duration = via_plan(q0, qg, u, spec)
    if scene is None:
        return plan, duration
    todo = np.flatnonzero(~path_is_clear(plan, spec, scene))
    if todo.size == 0:
        return plan, duration
    free = free_candidates(q0[:, todo], qg[:, todo], spec, scene)
    # the nearest clear candidate to the network's action (ties: the grid's first)
    gap = _gaps(u[:, todo].astype(np.float64))
    best = np.argmin(np.where(free, gap, np.inf), axis=1)
    found = free.any(axis=1)
    go, stay = todo[found], todo[~found]
    if go.size:
        plan[:, go], duration[go] = via_plan(q0[:, go], qg[:, go], VIA_CANDIDATES[best[found]].T, spec)
    plan[:, stay] = np.tile(q0[:, stay], (3, 1))  # no clear path: the arm stays where it is
    duration[stay] = spec.dt
    return plan, duration


def _gaps(u: np.ndarray) -> np.ndarray:
    """The squared distance (N, candidates) from actions ``u`` (3, N) to each of [`VIA_CANDIDATES`][], summed
    joint by joint as ``(d0 + d1) + d2`` (what a sum over the last axis of (N, candidates, 3) gives, without
    its slow reduction over three numbers)."""
    d = [np.square(u[i][:, None] - VIA_CANDIDATES[None, :, i]) for i in range(3)]
    return (d[0] + d[1]) + d[2]


def via_point(plan: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """The ``"joint_via"`` motion's angles (3, N) at the share ``tau`` (N,) of its duration."""
    return bezier_q(plan, minimum_jerk_s(np.clip(tau, 0.0, 1.0)))
