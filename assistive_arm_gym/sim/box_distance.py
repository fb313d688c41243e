"""The signed distance from segments to boxes, compiled: the exact solve under every clearance to a scene's
boxes ([`clearance`][assistive_arm_gym.sim.scene.clearance]).

One loop over the lanes, the parts and the boxes, each a few dozen float64 operations, so a call costs
about the same per lane on ten lanes as on ten thousand: the step's clearance computes only the few
lanes near contact exactly, and in numpy each of those calls cost dozens of array operations whatever
their size. The arithmetic is float64 whatever the lanes' dtype; a float32 result is rounded once, at
the end.

The distance from a segment ``x(t) = a + t d`` (t in [0, 1]) to the axis-aligned box ``[-h, h]`` is the
minimum of ``f(t) = |x(t) - clip(x(t), -h, h)|``, convex in ``t``. Its half-derivative
``g(t) = d . (x(t) - clip(x(t)))`` is linear between the six ``t`` where a coordinate crosses a face, so
the minimum is at an end or, where ``g`` changes sign inside, between the last crossing where ``g < 0``
and the first where it is not, found there by linear interpolation (exact: ``g`` is linear on that
stretch). A segment that touches the box gets minus its deepest point's depth, ``min_t max_i
(|x_i(t)| - h_i)``: the minimum of the upper envelope of six lines, at an end or where two cross.
Compiled with numba (in ``sim/_box_kernels.py``, imported on first use) and cached on disk next to that file,
or in numba's own cache folder where that is not writable.
"""

from __future__ import annotations

import numpy as np

__all__ = ["chain_box_distance", "segment_box_distance"]


def chain_box_distance(
    chain: np.ndarray, which: np.ndarray, radii: np.ndarray, centre: np.ndarray, half: np.ndarray, yaw: np.ndarray, dtype
) -> np.ndarray:
    """The clearance (S, B, N) of the parts ``which`` (S,) of an arm's chain, points (3, K, N) in the base frame
    (part ``k`` the capsule from point ``k`` to ``k + 1``, the last point's part the hand's sphere), with radii
    ``radii`` (S,), to boxes centred at ``centre`` (B, 3) with half sizes ``half`` (B, 3) turned by ``yaw``
    (B,) about z: the signed distance less the radius, m, in ``dtype``."""
    out = np.empty((len(which), len(centre), chain.shape[2]), np.float64)
    from assistive_arm_gym.sim._box_kernels import chain_kernel  # compiled with numba: imported on first use

    chain_kernel(
        np.ascontiguousarray(chain, np.float64), np.ascontiguousarray(which, np.int64), np.ascontiguousarray(radii, np.float64),
        np.ascontiguousarray(centre, np.float64), np.ascontiguousarray(half, np.float64),
        np.cos(yaw).astype(np.float64), np.sin(yaw).astype(np.float64), out,
    )  # fmt: skip
    return out.astype(dtype, copy=False)


def segment_box_distance(a: np.ndarray, b: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Signed distance from segments ``a -> b`` (3, M) to the axis-aligned boxes ``[-half, half]``
    (``half`` (3, M) or (3, 1)), m: positive outside, minus the deepest point's depth inside."""
    m = max(a.shape[1], b.shape[1])
    shape = (3, m)
    out = np.empty(m, np.float64)
    from assistive_arm_gym.sim._box_kernels import segment_kernel  # compiled with numba: imported on first use

    a, b, half = (np.ascontiguousarray(np.broadcast_to(np.asarray(v, np.float64), shape)) for v in (a, b, half))
    segment_kernel(a, b, half, out)
    return out
