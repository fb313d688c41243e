"""The compiled kernels of [`box_distance`][assistive_arm_gym.sim.box_distance], in a module of their own so
that numba is imported (about 0.35 s) only by the first process that solves a box, not by every command."""

from __future__ import annotations

import math

from numba import njit

__all__ = ["chain_kernel", "segment_kernel"]

_TOUCH = 1e-9
"""A distance at or below this, m, is a touch: the depth is computed instead (rounding)."""


@njit(cache=True, nogil=True)
def _distance(ax: float, ay: float, az: float, dx: float, dy: float, dz: float, hx: float, hy: float, hz: float) -> float:
    """The signed distance of the segment ``a -> a + d`` to the box ``[-h, h]`` (see the module)."""
    a = (ax, ay, az)
    d = (dx, dy, dz)
    h = (hx, hy, hz)
    g0 = 0.0
    g1 = 0.0
    na = 0.0
    nb = 0.0
    for i in range(3):
        e0 = a[i] - min(max(a[i], -h[i]), h[i])
        b = a[i] + d[i]
        e1 = b - min(max(b, -h[i]), h[i])
        g0 += d[i] * e0
        g1 += d[i] * e1
        na += e0 * e0
        nb += e1 * e1
    if g0 >= 0.0:
        out = math.sqrt(na)
    elif g1 <= 0.0:
        out = math.sqrt(nb)
    else:
        lo, hi = 0.0, 1.0
        for i in range(3):
            if d[i] == 0.0:
                continue
            for face in (h[i], -h[i]):
                c = min(max((face - a[i]) / d[i], 0.0), 1.0)
                g = _slope(a, d, h, c)
                if g < 0.0:
                    lo = max(lo, c)
                else:
                    hi = min(hi, c)
        g_lo, g_hi = _slope(a, d, h, lo), _slope(a, d, h, hi)
        t = lo - g_lo * (hi - lo) / (g_hi - g_lo) if g_hi > g_lo else hi
        t = min(max(t, lo), hi)
        s = 0.0
        for i in range(3):
            x = a[i] + t * d[i]
            e = x - min(max(x, -h[i]), h[i])
            s += e * e
        out = math.sqrt(s)
    if out <= _TOUCH:
        out = _depth(a, d, h)
    return out


@njit(cache=True, nogil=True, inline="always")
def _slope(a, d, h, t):
    """``g(t)``: half the derivative of the squared distance along the segment."""
    g = 0.0
    for i in range(3):
        x = a[i] + t * d[i]
        g += d[i] * (x - min(max(x, -h[i]), h[i]))
    return g


@njit(cache=True, nogil=True)
def _depth(a, d, h):
    """``min(min_t max_i(|x_i(t)| - h_i), 0)`` over t in [0, 1]: at an end or where two of the six lines cross."""
    slope = (d[0], d[1], d[2], -d[0], -d[1], -d[2])
    icpt = (a[0] - h[0], a[1] - h[1], a[2] - h[2], -a[0] - h[0], -a[1] - h[1], -a[2] - h[2])
    best = min(_envelope(slope, icpt, 0.0), _envelope(slope, icpt, 1.0))
    for k in range(6):
        for m in range(k + 1, 6):
            den = slope[k] - slope[m]
            if den != 0.0:
                t = (icpt[m] - icpt[k]) / den
                if 0.0 < t < 1.0:
                    best = min(best, _envelope(slope, icpt, t))
    return min(best, 0.0)


@njit(cache=True, nogil=True, inline="always")
def _envelope(slope, icpt, t):
    top = slope[0] * t + icpt[0]
    for k in range(1, 6):
        top = max(top, slope[k] * t + icpt[k])
    return top


@njit(cache=True, nogil=True)
def chain_kernel(chain, which, radii, centre, half, cos, sin, out):
    k_last = chain.shape[1] - 1
    for n in range(chain.shape[2]):
        for b in range(centre.shape[0]):
            cx, cy, cz, c, s = centre[b, 0], centre[b, 1], centre[b, 2], cos[b], sin[b]
            for i in range(which.shape[0]):
                k = which[i]
                e = min(k + 1, k_last)  # the last part is the hand's sphere: start = end
                px, py, pz = chain[0, k, n] - cx, chain[1, k, n] - cy, chain[2, k, n] - cz
                qx, qy, qz = chain[0, e, n] - cx, chain[1, e, n] - cy, chain[2, e, n] - cz
                ax, ay = c * px + s * py, c * py - s * px
                bx, by = c * qx + s * qy, c * qy - s * qx
                dist = _distance(ax, ay, pz, bx - ax, by - ay, qz - pz, half[b, 0], half[b, 1], half[b, 2])
                out[i, b, n] = dist - radii[i]


@njit(cache=True, nogil=True)
def segment_kernel(a, b, half, out):
    for n in range(a.shape[1]):
        out[n] = _distance(a[0, n], a[1, n], a[2, n], b[0, n] - a[0, n], b[1, n] - a[1, n], b[2, n] - a[2, n],
                           half[0, n], half[1, n], half[2, n])  # fmt: skip
