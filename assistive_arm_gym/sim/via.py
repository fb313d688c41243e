"""Via motions and their safety filter: the quadratic Bézier in joint space of the ``"joint_via"``
and ``"checked_via"`` action modes, its minimum-jerk timing, and the proof that a path stays clear
of a scene (:func:`path_is_clear`), with the fallback candidates of ``"checked_via"``."""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from assistive_arm_gym.sim.arm import ArmSpec
from assistive_arm_gym.sim.minimum_jerk import minimum_jerk_s
from assistive_arm_gym.sim.scene import Scene, clearance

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
Bézier's parameter: the ends and the middle); :func:`path_is_clear` halves the stretches between them
where it needs to."""

CHECK_HALVINGS = 11
"""How many times :func:`path_is_clear` may halve a stretch of path it cannot yet prove clear."""
PROOF_EXACT = 0.02  # m: a clearance above this may be a lower bound in the proof (it is conservative)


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
    duration = (rate / (VIA_SPEED_SHARE * spec.joint_speeds[:, None])).max(axis=(0, 1))
    return plan, np.maximum(duration, spec.dt)


def bezier_q(plan: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Angles (3, M) of ``"joint_via"`` plans (9, M) at Bézier parameters ``s`` (broadcast against (3, M))."""
    return (1.0 - s) ** 2 * plan[0:3] + 2.0 * (1.0 - s) * s * plan[3:6] + s * s * plan[6:9]


def bezier_rate(plan: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``|dq/ds|`` (3, M) of ``"joint_via"`` plans (9, M) at Bézier parameters ``s``: linear in ``s``."""
    return np.abs(2.0 * (1.0 - s) * (plan[3:6] - plan[0:3]) + 2.0 * s * (plan[6:9] - plan[3:6]))


def bezier(plan: np.ndarray, s: np.ndarray, spec: ArmSpec) -> tuple[np.ndarray, np.ndarray]:
    """Angles (3, M) of ``"joint_via"`` plans (9, M) at Bézier parameters ``s`` (M,), joint limits applied,
    and ``|dq/ds|`` there (3, M)."""
    lim = spec.qlim
    return np.clip(bezier_q(plan, s), lim[:, :1], lim[:, 1:]), bezier_rate(plan, s)


def path_is_clear(plan: np.ndarray, spec: ArmSpec, scene: Scene) -> np.ndarray:
    """Whether the arm stays clear of ``scene`` all along ``"joint_via"`` plans (9, N), joint limits applied
    (N,): a proof, not a sample.

    The clearance is computed at :data:`CHECK_POINTS` points. Between two neighbours with clearances
    ``c_a``, ``c_b`` no arm point moves farther than ``δ`` (each joint's turn, bounded by ``|dq/ds|`` at
    the ends since it is linear in ``s``, times its :attr:`~assistive_arm_gym.sim.arm.ArmSpec.chain_lengths`),
    so the clearance there is at least ``(c_a + c_b - δ) / 2``. A stretch where that bound is not positive
    is halved, up to :data:`CHECK_HALVINGS` times; one still unproven counts as not clear."""
    n = plan.shape[1]
    chain = spec.chain_lengths
    s = np.repeat(np.linspace(0.0, 1.0, CHECK_POINTS), n)
    lane = np.tile(np.arange(n), CHECK_POINTS)
    q, rate = bezier(plan[:, lane], s, spec)
    c = clearance(q, spec, scene, exact_below=PROOF_EXACT)
    clear = ~np.isin(np.arange(n), lane[c <= 0.0])
    # stretches between neighbours: (lane, s_a, s_b, c_a, c_b, |dq/ds|·chain at a and b)
    r = chain @ rate
    m = CHECK_POINTS
    shape = (m, n)
    s2, c2, r2 = s.reshape(shape), c.reshape(shape), r.reshape(shape)
    ln = np.broadcast_to(np.arange(n), (m - 1, n)).ravel()
    sa, sb, ca, cb = s2[:-1].ravel(), s2[1:].ravel(), c2[:-1].ravel(), c2[1:].ravel()
    ra, rb = r2[:-1].ravel(), r2[1:].ravel()
    for _ in range(CHECK_HALVINGS + 1):
        open_ = clear[ln] & (ca + cb <= np.maximum(ra, rb) * (sb - sa))
        if not open_.any():
            break
        ln, sa, sb, ca, cb, ra, rb = (x[open_] for x in (ln, sa, sb, ca, cb, ra, rb))
        sm = 0.5 * (sa + sb)
        qm, ratem = bezier(plan[:, ln], sm, spec)
        cm, rm = clearance(qm, spec, scene, exact_below=PROOF_EXACT), chain @ ratem
        clear[ln[cm <= 0.0]] = False
        ln, sa, sb = np.concatenate([ln, ln]), np.concatenate([sa, sm]), np.concatenate([sm, sb])
        ca, cb = np.concatenate([ca, cm]), np.concatenate([cm, cb])
        ra, rb = np.concatenate([ra, rm]), np.concatenate([rm, rb])
    else:
        clear[ln] = False
    return clear


_FREE: OrderedDict[tuple, np.ndarray] = OrderedDict()
_FREE_SIZE = 8192


def free_candidates(q0: np.ndarray, qg: np.ndarray, spec: ArmSpec, scene: Scene) -> np.ndarray:
    """Which of :data:`VIA_CANDIDATES` give a clear path (:func:`path_is_clear`) from ``q0`` (3, N) to
    ``qg`` (3, N), (N, candidates). A pure function of the motion's ends, remembered for the last
    8,192 of them: a search evaluates the same training tasks generation after generation."""
    ends = np.ascontiguousarray(np.vstack([q0, qg]).T)  # (N, 6)
    keys = [(spec, scene, row.tobytes()) for row in ends]
    rows = {k: _FREE[k] for k in keys if k in _FREE}
    new = {k: i for i, k in enumerate(keys) if k not in rows}
    if new:
        idx = np.fromiter(new.values(), dtype=np.intp)
        m = len(VIA_CANDIDATES)
        lanes = np.repeat(idx, m)
        p, _ = via_plan(q0[:, lanes], qg[:, lanes], np.tile(VIA_CANDIDATES.T, (1, idx.size)), spec)
        rows.update(zip(new, path_is_clear(p, spec, scene).reshape(-1, m)))
        _FREE.update((k, rows[k]) for k in new)
        while len(_FREE) > _FREE_SIZE:
            _FREE.popitem(last=False)
    return np.array([rows[k] for k in keys]).reshape(len(keys), len(VIA_CANDIDATES))


def checked_via_plan(
    q0: np.ndarray, qg: np.ndarray, u: np.ndarray, spec: ArmSpec, scene: Scene | None
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`via_plan` with the ``"checked_via"`` safety filter: where :func:`path_is_clear` cannot prove
    the network's path clear, the nearest clear one of :data:`VIA_CANDIDATES` (distance to ``u``), or
    no motion at all where none is."""
    plan, duration = via_plan(q0, qg, u, spec)
    if scene is None:
        return plan, duration
    todo = np.flatnonzero(~path_is_clear(plan, spec, scene))
    if todo.size == 0:
        return plan, duration
    free = free_candidates(q0[:, todo], qg[:, todo], spec, scene)
    # the nearest clear candidate to the network's action (ties: the grid's first)
    gap = np.square(u[:, todo].T.astype(np.float64)[:, None, :] - VIA_CANDIDATES[None]).sum(axis=2)
    best = np.argmin(np.where(free, gap, np.inf), axis=1)
    found = free.any(axis=1)
    go, stay = todo[found], todo[~found]
    if go.size:
        plan[:, go], duration[go] = via_plan(q0[:, go], qg[:, go], VIA_CANDIDATES[best[found]].T, spec)
    plan[:, stay] = np.tile(q0[:, stay], (3, 1))  # no clear path: the arm stays where it is
    duration[stay] = spec.dt
    return plan, duration


def via_point(plan: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """The ``"joint_via"`` motion's angles (3, N) at the share ``tau`` (N,) of its duration."""
    return bezier_q(plan, minimum_jerk_s(np.clip(tau, 0.0, 1.0)))
