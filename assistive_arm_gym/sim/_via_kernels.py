"""The compiled loops of [`path_is_clear`][assistive_arm_gym.sim.via.path_is_clear]: the Bézier's points and
speed bounds, and the bookkeeping of the stretches the proof halves. In a module of their own so that numba
is imported only by a process that checks a path in a scene.

The proof's points are held in a pool, a row each: ``lane`` (P,), the plan it lies on; ``s`` (P,), its
Bézier parameter; ``c`` (P, G), each group's clearance there (a bound, or exact where ``x`` (P, G) says
so); ``r`` (P, G), each group's speed bound there (a point's row is one cache line). A stretch is a pair
of points ``a``, ``b`` (K,): neighbours share a point, so an exact clearance computed for one serves both.
Arithmetic in float64, in the order the proof states it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["ends_to_solve", "points", "split"]


@njit(cache=True, nogil=True)
def points(plan, lanes, s, lo, hi, lever, q, r):
    """The angles ``q`` (3, M) of plans (9, N)'s ``lanes`` (M,) at Bézier parameters ``s`` (M,), limits ``lo``,
    ``hi`` (3,) applied, and each group's speed bound ``r`` (G, M): ``lever`` (G, 3) times ``|dq/ds|``."""
    for k in range(lanes.shape[0]):
        n, t = lanes[k], s[k]
        u = 1.0 - t
        d0, d1, d2 = 0.0, 0.0, 0.0
        for i in range(3):
            p0, p1, p2 = plan[i, n], plan[3 + i, n], plan[6 + i, n]
            v = u * u * p0 + 2.0 * u * t * p1 + t * t * p2
            q[i, k] = min(max(v, lo[i]), hi[i])
            d = abs(2.0 * u * (p1 - p0) + 2.0 * t * (p2 - p1))
            if i == 0:
                d0 = d
            elif i == 1:
                d1 = d
            else:
                d2 = d
        for g in range(lever.shape[0]):
            r[g, k] = lever[g, 0] * d0 + lever[g, 1] * d1 + lever[g, 2] * d2


@njit(cache=True, nogil=True, inline="always")
def _open(a, b, s, c, r, g):
    """How far group ``g`` may move on the stretch from point ``a`` to ``b`` (``δ``), and its ends' clearances summed."""
    return max(r[a, g], r[b, g]) * (s[b] - s[a]), c[a, g] + c[b, g]


@njit(cache=True, nogil=True)
def ends_to_solve(a, b, lane, s, c, r, x, width, clear, need):
    """Mark in ``need`` (P, G) the points' groups to compute exactly: those still bounds at the ends of
    stretches of clear plans that are not yet proven but could be with exact ends (a bound lies at most
    ``width`` (G,) below the truth). Returns the points marked, each once."""
    n_groups = c.shape[1]
    marked = np.empty(2 * a.shape[0], np.int64)
    m = 0
    for k in range(a.shape[0]):
        pa, pb = a[k], b[k]
        if not clear[lane[pa]]:
            continue
        unproven, could = False, True
        for g in range(n_groups):
            reach, both = _open(pa, pb, s, c, r, g)
            unproven |= both <= reach
            could &= both + (width[g] if not (x[pa, g] and x[pb, g]) else 0.0) > reach
        if unproven and could:
            for p in (pa, pb):
                before, now = False, False
                for g in range(n_groups):
                    before |= need[p, g]
                    need[p, g] |= not x[p, g]
                    now |= need[p, g]
                if now and not before:
                    marked[m] = p
                    m += 1
    return marked[:m]


@njit(cache=True, nogil=True)
def split(a, b, lane, s, c, r, clear, used, out_a, out_b):
    """Halve the stretches of clear plans still unproven: each gets a new point at its middle, appended to
    the pool after its first ``used`` columns (its ``lane`` and ``s`` set; the caller computes the rest), and
    its halves are written into ``out_a``, ``out_b`` (room for 2K). Returns how many points it added."""
    n_groups = c.shape[1]
    m = 0
    for k in range(a.shape[0]):
        pa, pb = a[k], b[k]
        if not clear[lane[pa]]:
            continue
        for g in range(n_groups):
            reach, both = _open(pa, pb, s, c, r, g)
            if both <= reach:
                p = used + m
                lane[p], s[p] = lane[pa], 0.5 * (s[pa] + s[pb])
                out_a[2 * m], out_b[2 * m], out_a[2 * m + 1], out_b[2 * m + 1] = pa, p, p, pb
                m += 1
                break
    return m
