"""Action modes: how a clipped action (3, N) becomes joint increments of N lanes.

Actions (``action_mode``), clipped to [-1, 1]:

* ``"joint"`` (the paper's): joint increments ``u · max_step``;
* ``"hand_velocity"``: the hand's Cartesian velocity ``u · HAND_SPEED_MAX``, mapped to joint
  increments through the arm's Jacobian with damped least squares (resolved-rate control);
* ``"hand_acceleration"``: the change of the hand's velocity, ``v = v_{t-1} + u ·
  HAND_ACCEL_MAX · dt`` (at most ``HAND_SPEED_MAX``), then as ``"hand_velocity"``;
* ``"minimum_jerk"``: a minimum-jerk feedback generator moves the hand and the network chooses
  its parameters when the motion starts (a parametrised motion primitive): ``u_0`` sets the
  duration ``T = MJ_DURATION[0] + (u_0 + 1)/2 · (MJ_DURATION[1] - MJ_DURATION[0])``, stretched to
  at least the share ``(u_2 + 1)/2`` of the shortest duration its straight line allows at the
  joints' speed limits, and ``u_1`` how it ends: ``u_1 ≥ 0`` arrives at the goal at the speed
  ``u_1 · HAND_SPEED_MAX`` along the approach, ``u_1 < 0`` comes to rest ``-u_1 · MJ_STOP_SHORT``
  (at most 9 mm) before the goal on the line to it, inside the default tolerance: the gentlest
  arrival; later actions are ignored. Each step the quintic from the hand's position and the generator's
  velocity and acceleration to the goal (at that speed, zero acceleration) over the time left,
  ``max(T - t, dt)``, gives the next hand position, reached through the Jacobian as above.
  Where the joints cannot follow, the generator's clock ``t`` runs slower by as much as the
  step had to be scaled down, so the motion stretches instead of lagging (time scaling). The
  generator restarts from wherever the hand is, so it follows a moved goal or a perturbed arm.
* ``"joint_via"``: a joint-space motion through a via point the network chooses when the motion starts
  (for a scene, where a straight line may go through a box): from the start's angles ``q_0`` to the
  goal's elbow-down IK ``q_G`` along the quadratic Bézier through ``V = (q_0 + q_G)/2 + u ⊙ VIA_RANGE``
  (within the joint limits) at the Bézier's middle, timed on the minimum-jerk profile over the
  shortest duration that keeps every joint within ``VIA_SPEED_SHARE`` of its speed limit (the profile
  sampled at 33 points); later
  actions are ignored. ``u = 0`` is the straight line in joint space.
* ``"checked_via"``: ``"joint_via"`` whose path is checked against the scene before the arm moves
  (a safety filter): if [`path_is_clear`][assistive_arm_gym.sim.via.path_is_clear] cannot prove the Bézier clear of
  every box, the nearest of [`VIA_CANDIDATES`][assistive_arm_gym.sim.via.VIA_CANDIDATES] (distance to the network's
  ``u``) whose path is proven clear is taken instead; if none is, the arm stays where it is (a miss, never a
  collision). Without a scene it is ``"joint_via"``.

Every mode then respects the joint speed (the increment is scaled down as a whole, so the
direction stays) and the joint limits (angles are clipped).
"""

from __future__ import annotations

import numpy as np

from assistive_arm_gym.sim.arm import ArmSpec, hand_components, jacobian_components
from assistive_arm_gym.sim.ik import inverse_kinematics, tracking_ik
from assistive_arm_gym.sim.lanes import Lanes
from assistive_arm_gym.sim.minimum_jerk import MIN_JERK_PEAK, minimum_jerk_s
from assistive_arm_gym.sim.scene import Scene
from assistive_arm_gym.sim.via import checked_via_plan, via_point

__all__ = [
    "ACTION_MODES",
    "HAND_SPEED_MAX",
    "HAND_ACCEL_MAX",
    "DLS_DAMPING",
    "MJ_DURATION",
    "MJ_STOP_SHORT",
    "check_action_mode",
    "joint_increments",
    "joint_limits",
    "latched",
    "PRIMITIVES",
]

ACTION_MODES = ("joint", "hand_velocity", "hand_acceleration", "minimum_jerk", "joint_via", "checked_via")
PRIMITIVES = ("minimum_jerk", "joint_via", "checked_via")
"""The action modes whose first action chooses the whole motion (a parametrised motion primitive)."""

HAND_SPEED_MAX = 0.5
"""Hand speed an action of 1 commands in ``"hand_velocity"`` mode (and the cap of
``"hand_acceleration"``), m/s."""

HAND_ACCEL_MAX = 4.0
"""Hand acceleration an action of 1 commands in ``"hand_acceleration"`` mode, m/s²."""

MJ_DURATION = (0.2, 3.0)
"""Shortest and longest motion a ``"minimum_jerk"`` action can ask for, s."""

MJ_STOP_SHORT = 0.009
"""Farthest before the goal a ``"minimum_jerk"`` action can ask to come to rest, m: inside the
default 1 cm goal tolerance, so that no ending a network chooses misses the goal."""

DLS_DAMPING = 0.02
"""λ of the damped least squares ``dq = Jᵀ (J Jᵀ + λ² I)⁻¹ dx``, m: near a singularity the arm
moves less rather than fast."""


def check_action_mode(mode: str) -> str:
    if not isinstance(mode, str) or mode not in ACTION_MODES:
        raise ValueError(f"action mode must be one of {ACTION_MODES}, got {mode!r}")
    return mode


def _dls_increments(q: np.ndarray, hand: np.ndarray, dx: np.ndarray, spec: ArmSpec) -> np.ndarray:
    """Joint increments (3, N) that move the hand by ``dx`` (3, N): ``Jᵀ (J Jᵀ + λ² I)⁻¹ dx``."""
    J = jacobian_components(q, spec, hand)  # (3, 3, N)
    # M = J Jᵀ + λ² I is symmetric: its six entries, then the solve by the adjugate.
    m00, m01, m02 = (J[0] * J[0]).sum(0), (J[0] * J[1]).sum(0), (J[0] * J[2]).sum(0)
    m11, m12, m22 = (J[1] * J[1]).sum(0), (J[1] * J[2]).sum(0), (J[2] * J[2]).sum(0)
    lam2 = DLS_DAMPING * DLS_DAMPING
    m00, m11, m22 = m00 + lam2, m11 + lam2, m22 + lam2
    c00, c01, c02 = m11 * m22 - m12 * m12, m02 * m12 - m01 * m22, m01 * m12 - m02 * m11
    c11, c12, c22 = m00 * m22 - m02 * m02, m01 * m02 - m00 * m12, m00 * m11 - m01 * m01
    inv_det = 1.0 / (m00 * c00 + m01 * c01 + m02 * c02)
    y0 = (c00 * dx[0] + c01 * dx[1] + c02 * dx[2]) * inv_det
    y1 = (c01 * dx[0] + c11 * dx[1] + c12 * dx[2]) * inv_det
    y2 = (c02 * dx[0] + c12 * dx[1] + c22 * dx[2]) * inv_det
    return J[0] * y0 + J[1] * y1 + J[2] * y2  # Jᵀ y: row r of J times y_r


def _needed_duration(q: np.ndarray, goal: np.ndarray, spec: ArmSpec, samples: int = 16) -> np.ndarray:
    """The shortest duration (s) of a straight-line minimum-jerk reach from joint angles ``q``
    (3, N) to ``goal`` (3, N), float64, that keeps every joint within its speed limit: the joint
    angles of ``samples + 1`` points of the path (IK on the start's branch), their largest
    change between neighbours at the limit. Where a point has no such solution, the joint-space
    estimate of the goal's solution (a minimum-jerk move peaks at MIN_JERK_PEAK x its average speed)
    stands in, or nothing where that has none either."""
    n = q.shape[1]
    s = minimum_jerk_s(np.linspace(0.0, 1.0, samples + 1))
    hand = hand_components(q, spec)
    points = (hand[:, None, :] + s[None, :, None] * (goal - hand)[:, None, :]).reshape(3, -1)  # (3, (samples+1) N)
    start = np.repeat(q[:, None, :], samples + 1, axis=1).reshape(3, -1)
    path, ok = tracking_ik(points, start, spec, max_change=np.inf)
    path, ok = path.reshape(3, samples + 1, n), ok.reshape(samples + 1, n)
    speed = spec.joint_speeds  # each joint at its own limit: the slowest to arrive sets the duration
    step = (np.abs(np.diff(path, axis=1)) * samples / speed[:, None, None]).max(axis=(0, 1))
    joint_space = np.where(ok[-1], (MIN_JERK_PEAK * np.abs(path[:, -1] - q) / speed[:, None]).max(axis=0), 0.0)
    return np.where(ok.all(axis=0), step, joint_space)


def _minimum_jerk_timing(q: np.ndarray, goal: np.ndarray, u: np.ndarray, spec: ArmSpec) -> np.ndarray:
    """Duration (s), arrival speed (m/s) and stop-short distance (m) of a ``"minimum_jerk"`` motion
    from its first action ``u``: the duration asked for by ``u_0``, at least the share
    ``(u_2 + 1)/2`` of what the joints need (`_needed_duration`); ``u_1`` the ending."""
    lo, hi = MJ_DURATION
    duration = lo + (u[0] + 1.0) * (0.5 * (hi - lo))
    needed = _needed_duration(q.astype(np.float64), goal.astype(np.float64), spec).astype(q.dtype)
    return np.stack(
        [
            np.maximum(duration, needed * ((u[2] + 1.0) * 0.5)),
            np.maximum(u[1], 0) * HAND_SPEED_MAX,
            np.maximum(-u[1], 0) * MJ_STOP_SHORT,
        ]
    )


def _minimum_jerk_weights(e: np.ndarray, timing: np.ndarray, clock: np.ndarray, dt: float) -> tuple[np.ndarray, ...]:
    """What the ``"minimum_jerk"`` generator needs this step: the time left ``T`` (N,) and ``kappa``
    (N,), the arrival velocity per metre of the goal error ``e`` (3, N) (it points along ``e``)."""
    T = np.maximum(timing[0] - clock, dt)
    dist = np.sqrt(np.square(e).sum(axis=0))
    return T, timing[1] / np.maximum(dist, 1e-9)


def _quintic_step(e: np.ndarray, vel: np.ndarray, acc: np.ndarray, T: np.ndarray, kappa: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Displacement after ``h`` (N,) of the quintic from the hand (velocity ``vel``, acceleration
    ``acc``) to the goal ``e`` away, arriving at velocity ``kappa e`` with zero acceleration at ``T``.

    The quintic's coefficients are linear in ``e``, ``vel`` and ``acc``, so its value is
    ``A e + B vel + C acc`` with per-lane weights in ``s = h / T`` (three vector operations
    instead of a polynomial per component)."""
    s = h / T
    s3 = s * s * s
    s4, s5 = s3 * s, s3 * s * s
    A = 10 * s3 - 15 * s4 + 6 * s5 + kappa * T * (-4 * s3 + 7 * s4 - 3 * s5)
    B = h - T * (6 * s3 - 8 * s4 + 3 * s5)
    C = 0.5 * h * h - T * T * (1.5 * s3 - 1.5 * s4 + 0.5 * s5)
    return e * A + vel * B + acc * C


def _quintic_rates(
    e: np.ndarray, vel: np.ndarray, acc: np.ndarray, T: np.ndarray, kappa: np.ndarray, h: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration of the same quintic after ``h`` (N,)."""
    s = h / T
    s2 = s * s
    s3, s4 = s2 * s, s2 * s2
    Av = (30 * s2 - 60 * s3 + 30 * s4) / T + kappa * (-12 * s2 + 28 * s3 - 15 * s4)
    Bv = 1 - 18 * s2 + 32 * s3 - 15 * s4
    Cv = h - T * (4.5 * s2 - 6 * s3 + 2.5 * s4)
    Aa = (60 * s - 180 * s2 + 120 * s3) / (T * T) + kappa * (-24 * s + 84 * s2 - 60 * s3) / T
    Ba = (-36 * s + 96 * s2 - 60 * s3) / T
    Ca = 1 - 9 * s + 18 * s2 - 10 * s3
    return e * Av + vel * Bv + acc * Cv, e * Aa + vel * Ba + acc * Ca


_LIMITS: dict[tuple[int, str], tuple[ArmSpec, np.ndarray, np.ndarray]] = {}


def joint_limits(spec: ArmSpec, dtype) -> tuple[np.ndarray, np.ndarray]:
    """``spec.qlim`` (3, 2) and ``spec.max_step`` as a column (3, 1) in ``dtype``, read-only, made once per arm:
    every step needs them, and building them from the spec's joints cost more than a small batch's step."""
    key = (id(spec), np.dtype(dtype).char)
    hit = _LIMITS.get(key)
    if hit is None or hit[0] is not spec:  # a new spec (or one at the address of a dead one)
        if len(_LIMITS) > 64:
            _LIMITS.clear()
        qlim, step = spec.qlim.astype(dtype), spec.max_step.astype(dtype)[:, None]
        qlim.setflags(write=False)
        step.setflags(write=False)
        hit = _LIMITS[key] = (spec, qlim, step)
    return hit[1], hit[2]


def _increments(
    lanes: Lanes, sel: slice | np.ndarray, u: np.ndarray, spec: ArmSpec, mode: str, scene: Scene | None
) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
    """Joint increments of the lanes ``sel`` in ``mode``, and the generator's new state (the primitives)."""
    q, hand, delta = lanes.q[:, sel], lanes.hand[:, sel], lanes.delta[:, sel]
    if mode in ("joint_via", "checked_via"):
        plan, timing, clock = lanes.plan[:, sel], lanes.timing[:, sel], lanes.clock[sel]
        starting = lanes.steps[sel] == 0
        if starting.any():  # chosen at the start, then kept
            plan, timing = plan.copy(), timing.copy()
            q0 = q[:, starting].astype(np.float64)
            qg = inverse_kinematics(lanes.goal[:, sel][:, starting].T.astype(np.float64), spec).q.T
            us = u[:, starting]
            p, duration = checked_via_plan(q0, qg, us, spec, scene if mode == "checked_via" else None)
            plan[:, starting], timing[0, starting] = p.astype(plan.dtype), duration.astype(timing.dtype)
        h = np.full_like(clock, spec.dt)
        lim = spec.qlim
        target = np.clip(via_point(plan.astype(np.float64), (clock + h) / timing[0]), lim[:, :1], lim[:, 1:])
        dq = (target - q).astype(q.dtype)  # the Bezier where it stays within the joint limits, else on them
    elif mode == "joint":
        return u * joint_limits(spec, u.dtype)[1], None
    elif mode == "hand_velocity":
        dx = u * (HAND_SPEED_MAX * spec.dt)
    elif mode == "hand_acceleration":
        v = delta * (1.0 / spec.dt) + u * (HAND_ACCEL_MAX * spec.dt)
        speed = np.sqrt(np.square(v).sum(axis=0))
        dx = v * (np.minimum(1.0, HAND_SPEED_MAX / np.maximum(speed, 1e-12)) * spec.dt)
    elif mode == "minimum_jerk":
        vel, acc, clock, goal = lanes.ref_vel[:, sel], lanes.ref_acc[:, sel], lanes.clock[sel], lanes.goal[:, sel]
        timing = lanes.timing[:, sel]
        starting = lanes.steps[sel] == 0
        if starting.any():  # chosen at the start, then kept
            timing = timing.copy()
            timing[:, starting] = _minimum_jerk_timing(q[:, starting], goal[:, starting], u[:, starting], spec)
        e = goal - hand
        if np.any(timing[2] > 0):  # aim at the point where the motion is to come to rest
            dist = np.sqrt(np.square(e).sum(axis=0))
            e = e * np.maximum(0.0, 1.0 - timing[2] / np.maximum(dist, 1e-12))
        T, kappa = _minimum_jerk_weights(e, timing, clock, spec.dt)
        h = np.minimum(spec.dt, T)
        dx = _quintic_step(e, vel, acc, T, kappa, h)
    else:
        raise ValueError(f"action mode must be one of {ACTION_MODES}, got {mode!r}")
    if mode == "minimum_jerk":
        # the generator knows the next position exactly: reach it by IK on the arm's branch where that works
        # (in float64: arccos near full extension amplifies float32 rounding into jitter)
        q64 = q.astype(np.float64)
        q_next, ok = tracking_ik((hand + dx).astype(np.float64), q64, spec)
        dq = (q_next - q64).astype(q.dtype)
        if not ok.all():
            dq[:, ~ok] = _dls_increments(q[:, ~ok], hand[:, ~ok], dx[:, ~ok], spec)
    elif mode not in ("joint_via", "checked_via"):
        dq = _dls_increments(q, hand, dx, spec)
    limit = joint_limits(spec, dq.dtype)[1]
    scale = np.minimum(1.0, (limit / np.maximum(np.abs(dq), dq.dtype.type(1e-12))).min(axis=0))
    state = None
    if mode == "minimum_jerk":
        # the joints follow only a fraction of the step: the generator's clock advances by as much
        h = h * scale
        vel, acc = _quintic_rates(e, vel, acc, T, kappa, h)
        state = (vel, acc, clock + h, timing, lanes.plan[:, sel])
    elif mode in ("joint_via", "checked_via"):  # a step the joints could not follow in full delays the motion by as much
        state = (lanes.ref_vel[:, sel], lanes.ref_acc[:, sel], clock + h * scale, timing, plan)
    return (dq * scale).astype(q.dtype, copy=False), state


def joint_increments(
    lanes: Lanes,
    u: np.ndarray,
    spec: ArmSpec,
    action_mode: str | np.ndarray = "joint",
    scene: Scene | None = None,
) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
    """Joint increments (3, N) for clipped actions ``u`` (3, N), within the joint speed limit
    (a larger increment is scaled down as a whole, keeping its direction), and the primitives'
    next state: the minimum-jerk generator's velocity, acceleration, clock, timing and the via
    motion's plan (None if no lane uses a primitive).

    ``scene`` is what a ``"checked_via"`` motion's path is checked against.
    ``action_mode`` is one of `ACTION_MODES` for every lane, or an array (N,) of indices
    into it, one per lane (policies of several action modes evaluated together).
    """
    if isinstance(action_mode, str):
        return _increments(lanes, slice(None), u, spec, action_mode, scene)
    codes = np.asarray(action_mode)
    dq = np.empty_like(u)
    state = None
    for code in np.unique(codes):
        sel = codes == code
        dq[:, sel], part = _increments(lanes, sel, u[:, sel], spec, ACTION_MODES[int(code)], scene)
        if part is not None:
            if state is None:
                state = (lanes.ref_vel.copy(), lanes.ref_acc.copy(), lanes.clock.copy(), lanes.timing.copy(), lanes.plan.copy())
            state[0][:, sel], state[1][:, sel], state[2][sel], state[3][:, sel], state[4][:, sel] = part
    return dq, state


def latched(lanes: Lanes, action_mode: str | np.ndarray) -> np.ndarray | None:
    """Lanes whose action is fixed by their first one (a [`PRIMITIVES`][] mode after its first step)."""
    if isinstance(action_mode, str):
        return lanes.steps > 0 if action_mode in PRIMITIVES else None
    prim = np.isin(np.asarray(action_mode), [ACTION_MODES.index(m) for m in PRIMITIVES])
    return (lanes.steps > 0) & prim if prim.any() else None
