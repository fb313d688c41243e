"""The compiled loops of [`field`][assistive_arm_gym.sim.field] and of the scene step: the field's lookup, and
the step's carried bounds with the lookup of the lanes whose bound ran out, in one call. In a
module of their own so that numba is imported only by a process that steps in a scene.

A field is passed as its packed tables ([`ClearanceField.tables`][assistive_arm_gym.sim.field.ClearanceField.tables]):
per group ``joints`` (G,), ``lo``, ``inv`` (1 / cell), ``top`` (last vertex), ``lever`` (Lipschitz constant
times cell), ``strides`` (G, 3) and ``offset`` (G,) into ``values``, every group's vertices one after the
other. Arithmetic in float64 whatever the lanes' dtype (the bound is then rounded once; ``SLACK`` covers it).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["carry", "lookup"]


@njit(cache=True, nogil=True)
def _vertices(q, lanes, g, joints, lo, inv, top, lever, strides, offset, flat, margin):
    """Group ``g``'s nearest vertex to each lane ``lanes`` (M,) of ``q`` (3, N), as indices into ``values``
    (``flat`` (M,)), and the Lipschitz margins to them (``margin`` (M,)); a NaN angle reads the first vertex,
    its margin NaN. Joint by joint over all the lanes, branch-free, so that the loops are vectorised."""
    for k in range(lanes.shape[0]):
        flat[k] = offset[g]
        margin[k] = 0.0
    for i in range(joints[g]):
        l0, step, last, lev, stride = lo[g, i], inv[g, i], top[g, i], lever[g, i], strides[g, i]
        for k in range(lanes.shape[0]):
            t = (np.float64(q[i, lanes[k]]) - l0) * step
            r = np.floor(t + 0.5)
            r = min(r if r >= 0.0 else 0.0, last)  # NaN: vertex 0 (the margin is NaN)
            margin[k] += abs(t - r) * lev
            flat[k] += np.int64(r) * stride


@njit(cache=True, nogil=True)
def lookup(q, joints, lo, inv, top, lever, strides, offset, values, slack, out):
    """Every group's bound at every lane of ``q`` (3, N) into ``out`` (G, N)."""
    n = q.shape[1]
    lanes = np.arange(n)
    flat = np.empty(n, np.int64)
    margin = np.empty(n)
    for g in range(joints.shape[0]):
        _vertices(q, lanes, g, joints, lo, inv, top, lever, strides, offset, flat, margin)
        for k in range(n):
            out[g, k] = np.float64(values[flat[k]]) - margin[k] - slack


@njit(cache=True, nogil=True)
def carry(q, old_q, old, levers, active, rounding, use_field, joints, lo, inv, top, lever, strides, offset, values, slack, out):
    """The scene step's bounds after the move ``old_q`` -> ``q`` (3, N) into ``out`` (G, N), and which lanes need
    the exact clearance (N,) -- see ``sim.step._collide``.

    An active lane's group keeps ``old - levers . |q - old_q| - rounding``: how far the move can have brought it
    closer. Where one of a lane's groups falls to zero, the lane is stale: with ``use_field`` every group takes
    the larger of that and the field's bound, and the lane needs the exact clearance only if one is still zero
    or less; without, a stale lane needs it at once. A lane not active keeps ``old``. A NaN bound (a NaN
    angle) is never stale, nor collided.

    In passes, not one: the field's vertices are read in a loop of their own, so that the processor has many
    of those reads (mostly cache misses, the field is megabytes) in flight at once."""
    n_groups, n_lanes = old.shape
    ran_out = np.zeros(n_lanes, np.bool_)
    for g in range(n_groups):  # branch-free, so that it is vectorised
        l0, l1, l2 = levers[g, 0], levers[g, 1], levers[g, 2]
        for n in range(n_lanes):
            d = l0 * abs(np.float64(q[0, n]) - np.float64(old_q[0, n])) + l1 * abs(np.float64(q[1, n]) - np.float64(old_q[1, n]))
            c = np.float64(old[g, n]) - (d + l2 * abs(np.float64(q[2, n]) - np.float64(old_q[2, n]))) - rounding
            out[g, n] = c if active[n] else old[g, n]
            ran_out[n] |= active[n] & (c <= 0.0)
    if not use_field:
        return ran_out
    stale = np.flatnonzero(ran_out)
    m = len(stale)
    need = np.zeros(n_lanes, np.bool_)
    flat = np.empty((n_groups, m), np.int64)
    margin = np.empty((n_groups, m))
    for g in range(n_groups):
        _vertices(q, stale, g, joints, lo, inv, top, lever, strides, offset, flat[g], margin[g])
    read = np.empty((n_groups, m), values.dtype)
    for g in range(n_groups):
        for k in range(m):
            read[g, k] = values[flat[g, k]]
    for g in range(n_groups):
        for k in range(m):
            n = stale[k]
            b = np.float64(read[g, k]) - margin[g, k] - slack
            c = b if math.isnan(b) else max(out[g, n], b)
            out[g, n] = c
            need[n] |= c <= 0.0
    return need
