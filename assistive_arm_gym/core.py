"""The simulation core: one batched step over N lanes and the paper's three objectives.

This is the only implementation of the arm's step, its termination and its objectives.
The single environment is a batch of one, the vector environment a batch of N, and the
population evaluator a batch of P controllers x K tasks.

Per-step terms (lane index dropped; ``p_t`` is the hand after step t, ``p_0`` the start,
``e_t = |goal - p_t|``, ``δ_t = p_t - p_{t-1}``, ``v_t = |δ_t| / dt`` the hand speed, ``δ_0 = 0``)::

    time_t      = 1
    distance_t  = |δ_t| - (e_{t-1} - e_t)
    stability_t = |δ_t - δ_{t-1}| / dt  +  w_end (v_t - v_{t-1})  +  w_vc [speed trend flips at t]

Summed over an episode of n steps they give the paper's objectives:

* ``f_time = n`` (eq. 5, number of steps);
* ``f_distance = L - sd + e_n`` with ``L = Σ|δ_t|`` the hand's path length and
  ``sd = e_0`` the straight line: eq. 6's ``Σ|rt_i| - sd``, plus the distance still left
  to the goal so that stopping short is never rewarded. Each term is ≥ 0 (triangle
  inequality); at the goal ``e_n`` ≤ the tolerance;
* ``f_stability = Σ|a_t| dt + w_end v_n + w_vc n_vc`` (eq. 7): accumulated hand
  acceleration (m/s), the speed at which the hand arrives (an abrupt stop is unstable)
  and the number of velocity changes ``n_vc``, counted as flips between speeding up and
  slowing down (changes smaller than ``speed_eps`` are ignored). With ``w_end ≤ 1`` each term is ≥ 0.

``stability="smooth"`` replaces eq. 7 by a measure a full glass would agree with (the start
from rest counted: ``v_0 = a_0 = 0``; ``a_t = (v_t - v_{t-1}) / dt`` the hand's acceleration
vector, ``j_t = (a_t - a_{t-1}) / dt`` its jerk)::

    f_stability = w_jerk sqrt(Σ_t |j_t|² dt)  +  w_peak max_t |a_t|  +  w_end v_n

the root of the integrated squared jerk (minimum-jerk motion minimises it for a given
distance and duration), the peak acceleration (what spills) and the arrival speed, each in
m/s with the weights' units. Per step it is decomposed by telescoping the running root and
the running maximum, so the episode sum is still exactly the objective.

The environment's reward is the negated vector ``-(time_t, distance_t, stability_t)``.
Lanes whose hand came within ``goal_tolerance`` of the goal are done: they stop changing
and contribute zero from then on, so their objectives stay frozen.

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

Every mode then respects the joint speed (the increment is scaled down as a whole, so the
direction stays) and the joint limits (angles are clipped).
"""

from __future__ import annotations

import difflib
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np

from .arm import ArmSpec, hand_components, jacobian_components, tracking_ik
from .tasks import Workspace

__all__ = [
    "MAX_EPISODE_STEPS",
    "OBJECTIVE_NAMES",
    "OBS_MODES",
    "OBS_SCALE",
    "VEL_SCALE",
    "ACTION_MODES",
    "STABILITY_MODES",
    "HAND_SPEED_MAX",
    "HAND_ACCEL_MAX",
    "DLS_DAMPING",
    "MJ_DURATION",
    "MJ_STOP_SHORT",
    "MIN_JERK_PEAK",
    "minimum_jerk_s",
    "ObjectiveConfig",
    "ReachConfig",
    "Lanes",
    "obs_dim",
    "check_action_mode",
    "joint_increments",
    "observe",
    "step",
    "step_components",
]

MAX_EPISODE_STEPS = 200
"""Steps before truncation (10 s at 50 ms): the env's ``register(max_episode_steps=...)``, the
vector envs and the evaluators all use this value."""
OBJECTIVE_NAMES = ("f_time", "f_distance", "f_stability")
OBS_MODES = ("paper", "joints", "motion", "motion_joints")
"""``"paper"``: (goal - hand) / OBS_SCALE (3 values, the paper's controller input);
``"joints"``: that, sin q, cos q, hand / OBS_SCALE (12); ``"motion"``: (goal - hand) /
OBS_SCALE, the hand's velocity / VEL_SCALE and the previous action (9: what a controller
needs to start and stop gently, and what makes the reward Markov); ``"motion_joints"``:
``"motion"`` plus sin q, cos q (15)."""
OBS_SCALE = 0.1
"""Observations divide positions by this, m (so 10 cm reads as 1.0). A constant of the
observation modes, not a setting: a controller trained on one scale only works on it."""
VEL_SCALE = 0.5
"""Observations divide the hand's velocity by this, m/s."""
ACTION_MODES = ("joint", "hand_velocity", "hand_acceleration", "minimum_jerk")
STABILITY_MODES = ("paper", "smooth")
HAND_SPEED_MAX = 0.5
"""Hand speed an action of 1 commands in ``"hand_velocity"`` mode (and the cap of
``"hand_acceleration"``), m/s."""
HAND_ACCEL_MAX = 4.0
"""Hand acceleration an action of 1 commands in ``"hand_acceleration"`` mode, m/s²."""
MIN_JERK_PEAK = 1.875
"""Peak speed of a minimum-jerk move relative to its average speed (d/dτ of 10τ³−15τ⁴+6τ⁵ at τ = ½)."""
MJ_DURATION = (0.2, 3.0)
"""Shortest and longest motion a ``"minimum_jerk"`` action can ask for, s."""
MJ_STOP_SHORT = 0.009
"""Farthest before the goal a ``"minimum_jerk"`` action can ask to come to rest, m: inside the
default 1 cm goal tolerance, so that no ending a network chooses misses the goal (measured: with
2 cm, networks that stop just inside on the training tasks stopped outside on 4-11 % of held-out
tasks)."""
DLS_DAMPING = 0.02
"""λ of the damped least squares ``dq = Jᵀ (J Jᵀ + λ² I)⁻¹ dx``, m: near a singularity the arm
moves less rather than fast."""


@dataclass(frozen=True)
class ObjectiveConfig:
    """Termination tolerance and the weights of eq. 7."""

    goal_tolerance: float = 0.01
    """Episode ends when the hand is this close to the goal, m."""
    w_end: float = 1.0
    """Weight of the arrival speed in f_stability (dimensionless; per-step terms stay ≥ 0 for w_end ≤ 1)."""
    w_vc: float = 0.02
    """Cost of one velocity change in f_stability, m/s."""
    speed_eps: float = 1e-3
    """Speed changes below this (m/s per step) count as no change when counting velocity changes;
    1 mm/s is far below anything a person would feel and far above rounding noise."""
    stability: str = "paper"
    """``"paper"``: eq. 7 as read here; ``"smooth"``: root integrated squared jerk, peak acceleration, arrival speed."""
    w_jerk: float = 0.05
    """``"smooth"``: weight of sqrt(Σ|jerk|² dt), s^1.5 (so the term is in m/s)."""
    w_peak: float = 0.25
    """``"smooth"``: weight of the peak hand acceleration, s (so the term is in m/s)."""

    def __post_init__(self) -> None:
        if not (self.goal_tolerance > 0 and np.isfinite(self.goal_tolerance)):
            raise ValueError(f"goal_tolerance must be a positive finite number, got {self.goal_tolerance}")
        for name in ("w_end", "w_vc", "speed_eps", "w_jerk", "w_peak"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value >= 0 and np.isfinite(value)):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if self.stability not in STABILITY_MODES:
            raise ValueError(f"stability must be one of {STABILITY_MODES}, got {self.stability!r}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> ObjectiveConfig:
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


@dataclass(frozen=True)
class ReachConfig:
    """One reaching problem as an environment sees it: the arm, the objectives, the observation
    mode and where resets draw tasks. Every env over the core is built from one of these."""

    obs_mode: str = "paper"
    """One of :data:`OBS_MODES`: ``"paper"`` (goal - hand, 3 values), ``"joints"`` (12), ``"motion"`` (9),
    ``"motion_joints"`` (15)."""
    action_mode: str = "joint"
    """One of :data:`ACTION_MODES`: ``"joint"`` (increments, the paper's), ``"hand_velocity"``,
    ``"hand_acceleration"``."""
    spec: ArmSpec = field(default_factory=ArmSpec)
    """The arm."""
    objective: ObjectiveConfig = field(default_factory=ObjectiveConfig)
    """Goal tolerance and the weights of eq. 7."""
    workspace: Workspace = field(default_factory=Workspace)
    """Where resets without options sample start and goal."""

    def __post_init__(self) -> None:
        obs_dim(self.obs_mode)
        check_action_mode(self.action_mode)
        for name, kind in (("spec", ArmSpec), ("objective", ObjectiveConfig), ("workspace", Workspace)):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"{name} must be a {kind.__name__}, got {type(getattr(self, name)).__name__}")

    @classmethod
    def build(cls, config: ReachConfig | None = None, **overrides: Any) -> ReachConfig:
        """``config`` (default: the paper's problem) with fields replaced by keyword.

        Keywords are this class's fields or :class:`ObjectiveConfig`'s (``goal_tolerance``,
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


_OBS_DIMS = {"paper": 3, "joints": 12, "motion": 9, "motion_joints": 15}


def obs_dim(mode: str) -> int:
    """Observation size of ``mode`` (see :data:`OBS_MODES`)."""
    if not isinstance(mode, str) or mode not in _OBS_DIMS:
        raise ValueError(f"observation mode must be one of {OBS_MODES}, got {mode!r}")
    return _OBS_DIMS[mode]


def check_action_mode(mode: str) -> str:
    if not isinstance(mode, str) or mode not in ACTION_MODES:
        raise ValueError(f"action mode must be one of {ACTION_MODES}, got {mode!r}")
    return mode


class Lanes:
    """State of N arms, component-major: vectors have shape (3, N), scalars (N,).

    Build with :meth:`start`; advance with :func:`step`. ``objectives`` (3, N) accumulates
    (f_time, f_distance, f_stability) in float64. ``action`` is the last action applied
    (clipped), ``accel`` the hand's last acceleration, ``jerk_sq`` and ``peak`` the running
    Σ|jerk|² dt and max |a| of the smooth stability measure, ``ref_vel``, ``ref_acc`` and
    ``clock`` the minimum-jerk generator's velocity, acceleration and time (s), ``timing`` the
    duration (s), arrival speed (m/s) and stop-short distance (m) its first action chose.
    """

    __slots__ = (
        "q",
        "goal",
        "hand",
        "delta",
        "speed",
        "trend",
        "dist",
        "start_dist",
        "steps",
        "done",
        "objectives",
        "action",
        "accel",
        "jerk_sq",
        "peak",
        "ref_vel",
        "ref_acc",
        "clock",
        "timing",
    )
    q: np.ndarray
    goal: np.ndarray
    hand: np.ndarray
    delta: np.ndarray
    speed: np.ndarray
    trend: np.ndarray
    dist: np.ndarray
    start_dist: np.ndarray
    steps: np.ndarray
    done: np.ndarray
    objectives: np.ndarray
    action: np.ndarray
    accel: np.ndarray
    jerk_sq: np.ndarray
    peak: np.ndarray
    ref_vel: np.ndarray
    ref_acc: np.ndarray
    clock: np.ndarray
    timing: np.ndarray

    def __init__(self, **arrays: np.ndarray) -> None:
        for k, v in arrays.items():
            setattr(self, k, v)

    @classmethod
    def start(cls, spec: ArmSpec, start_q: np.ndarray, goal: np.ndarray, dtype=np.float64) -> Lanes:
        """Lanes at rest at joint angles ``start_q`` (N, 3) with targets ``goal`` (N, 3).

        ``dtype`` is the precision of the kinematics (float64 for the envs; the evaluator
        may take float32 for speed). Objectives always accumulate in float64.
        """
        q = np.ascontiguousarray(np.asarray(start_q, dtype=np.float64).reshape(-1, 3).T, dtype=dtype)
        goal = np.ascontiguousarray(np.asarray(goal, dtype=np.float64).reshape(-1, 3).T, dtype=dtype)
        if q.shape != goal.shape:
            raise ValueError(f"start_q and goal must hold the same number of lanes, got {q.shape[1]} and {goal.shape[1]}")
        hand = hand_components(q, spec)
        n = q.shape[1]
        dist = np.sqrt(((goal - hand) ** 2).sum(axis=0))
        return cls(
            q=q,
            goal=goal,
            hand=hand,
            delta=np.zeros((3, n), dtype),
            speed=np.zeros(n, dtype),
            trend=np.zeros(n, np.int8),
            dist=dist,
            start_dist=dist.copy(),
            steps=np.zeros(n, dtype=np.int64),
            done=np.zeros(n, dtype=bool),
            objectives=np.zeros((3, n)),
            action=np.zeros((3, n), dtype),
            accel=np.zeros((3, n), dtype),
            jerk_sq=np.zeros(n, dtype),
            peak=np.zeros(n, dtype),
            ref_vel=np.zeros((3, n), dtype),
            ref_acc=np.zeros((3, n), dtype),
            clock=np.zeros(n, dtype),
            timing=np.zeros((3, n), dtype),
        )

    def __len__(self) -> int:
        return self.q.shape[1]

    def take(self, idx: np.ndarray) -> Lanes:
        """A new :class:`Lanes` holding copies of the lanes ``idx``."""
        return Lanes(**{k: getattr(self, k)[..., idx] for k in self.__slots__})

    def put(self, idx: np.ndarray, other: Lanes) -> None:
        """Write the lanes of ``other`` back into positions ``idx``."""
        for k in self.__slots__:
            getattr(self, k)[..., idx] = getattr(other, k)


def observe(lanes: Lanes, mode: str = "paper", spec: ArmSpec | None = None) -> np.ndarray:
    """Observations (N, obs_dim) in the lanes' dtype: ``(goal - hand) / OBS_SCALE`` first
    (``spec`` gives the control period the ``"motion"`` modes turn steps into velocities with)."""
    err = (lanes.goal - lanes.hand) * (1.0 / OBS_SCALE)
    if mode == "paper":
        return err.T
    if mode == "joints":
        return np.concatenate([err, np.sin(lanes.q), np.cos(lanes.q), lanes.hand * (1.0 / OBS_SCALE)]).T
    if mode in ("motion", "motion_joints"):
        vel = lanes.delta * (1.0 / (VEL_SCALE * (spec or ArmSpec()).dt))
        parts = [err, vel, lanes.action] + ([np.sin(lanes.q), np.cos(lanes.q)] if mode == "motion_joints" else [])
        return np.concatenate(parts).T
    raise ValueError(f"observation mode must be one of {OBS_MODES}, got {mode!r}")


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


def minimum_jerk_s(tau: np.ndarray) -> np.ndarray:
    """The minimum-jerk profile ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵``: 0 to 1 over τ in [0, 1], starting and
    ending at rest (the planners of :mod:`assistive_arm_gym.reference`, deploy's approach, and the
    joint-speed estimate of the ``"minimum_jerk"`` action mode all use this one)."""
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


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
    step = np.abs(np.diff(path, axis=1)).max(axis=(0, 1))  # rad per 1/samples of the duration
    joint_space = np.where(ok[-1], MIN_JERK_PEAK * np.abs(path[:, -1] - q).max(axis=0) / spec.max_joint_speed, 0.0)
    return np.where(ok.all(axis=0), step * samples / spec.max_joint_speed, joint_space)


def _minimum_jerk_timing(q: np.ndarray, goal: np.ndarray, u: np.ndarray, spec: ArmSpec) -> np.ndarray:
    """Duration (s), arrival speed (m/s) and stop-short distance (m) of a ``"minimum_jerk"`` motion
    from its first action ``u``: the duration asked for by ``u_0``, at least the share
    ``(u_2 + 1)/2`` of what the joints need (:func:`_needed_duration`); ``u_1`` the ending."""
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


def _increments(
    lanes: Lanes, sel: slice | np.ndarray, u: np.ndarray, spec: ArmSpec, mode: str
) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
    """Joint increments of the lanes ``sel`` in ``mode``, and the generator's new state (minimum_jerk)."""
    q, hand, delta = lanes.q[:, sel], lanes.hand[:, sel], lanes.delta[:, sel]
    if mode == "joint":
        return u * spec.max_step, None
    if mode == "hand_velocity":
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
    else:
        dq = _dls_increments(q, hand, dx, spec)
    scale = np.minimum(1.0, spec.max_step / np.maximum(np.abs(dq).max(axis=0), 1e-12))
    state = None
    if mode == "minimum_jerk":
        # the joints follow only a fraction of the step: the generator's clock advances by as much
        h = h * scale
        vel, acc = _quintic_rates(e, vel, acc, T, kappa, h)
        state = (vel, acc, clock + h, timing)
    return (dq * scale).astype(q.dtype, copy=False), state


def joint_increments(
    lanes: Lanes,
    u: np.ndarray,
    spec: ArmSpec,
    action_mode: str | np.ndarray = "joint",
) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
    """Joint increments (3, N) for clipped actions ``u`` (3, N), within the joint speed limit
    (a larger increment is scaled down as a whole, keeping its direction), and the
    minimum-jerk generator's next velocity, acceleration, clock and timing (None if no lane uses it).

    ``action_mode`` is one of :data:`ACTION_MODES` for every lane, or an array (N,) of indices
    into it, one per lane (policies of several action modes evaluated together).
    """
    if isinstance(action_mode, str):
        return _increments(lanes, slice(None), u, spec, action_mode)
    codes = np.asarray(action_mode)
    dq = np.empty_like(u)
    state = None
    for code in np.unique(codes):
        sel = codes == code
        dq[:, sel], part = _increments(lanes, sel, u[:, sel], spec, ACTION_MODES[int(code)])
        if part is not None:
            if state is None:
                state = (lanes.ref_vel.copy(), lanes.ref_acc.copy(), lanes.clock.copy(), lanes.timing.copy())
            state[0][:, sel], state[1][:, sel], state[2][sel], state[3][:, sel] = part
    return dq, state


def _latched(lanes: Lanes, action_mode: str | np.ndarray) -> np.ndarray | None:
    """Lanes whose action is fixed by their first one (``"minimum_jerk"`` after its first step)."""
    code = ACTION_MODES.index("minimum_jerk")
    if isinstance(action_mode, str):
        return lanes.steps > 0 if action_mode == "minimum_jerk" else None
    mj = np.asarray(action_mode) == code
    return (lanes.steps > 0) & mj if mj.any() else None


def step(
    lanes: Lanes, action: np.ndarray, spec: ArmSpec, cfg: ObjectiveConfig | None = None, action_mode: str | np.ndarray = "joint"
) -> np.ndarray:
    """Advance every lane one control period, in place; returns the reward (3, N), float64.

    ``action`` (N, 3) is clipped to [-1, 1] and turned into joint increments by
    ``action_mode`` (see the module docstring), at most ``spec.max_step`` per joint; the joint
    limits are enforced by clipping the angles. ``lanes.done`` marks terminated lanes; done
    lanes do not move and earn zero.
    """
    cfg = cfg or ObjectiveConfig()
    act = np.asarray(action, dtype=np.float64)
    if act.ndim != 2 or act.shape[1] != 3 or act.shape[0] != len(lanes):
        raise ValueError(f"action must have shape ({len(lanes)}, 3), got {act.shape}")
    return -step_components(lanes, act.T.astype(lanes.q.dtype), spec, cfg, action_mode)


def step_components(
    lanes: Lanes, act: np.ndarray, spec: ArmSpec, cfg: ObjectiveConfig, action_mode: str | np.ndarray = "joint"
) -> np.ndarray:
    """:func:`step` with a component-major action (3, N), unchecked; returns the costs (3, N).

    Costs are the per-step objective terms (the reward negated), in the lanes' dtype.
    """
    frozen = lanes.done.any()
    dtype = lanes.q.dtype
    lim = spec.qlim.astype(dtype)
    u = np.clip(act, -1.0, 1.0)
    dq, generator = joint_increments(lanes, u, spec, action_mode)
    latched = _latched(lanes, action_mode)
    if latched is not None:  # a minimum_jerk lane's action is its first one
        u = np.where(latched, lanes.action, u)
    if frozen:
        active = ~lanes.done
        dq *= active
    q = np.add(lanes.q, dq, out=dq)
    np.clip(q, lim[:, :1], lim[:, 1:], out=q)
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
            previous = (lanes.ref_vel, lanes.ref_acc, lanes.clock, lanes.timing)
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
        lanes.ref_vel, lanes.ref_acc, lanes.clock, lanes.timing = generator
    if smooth:
        lanes.accel, lanes.jerk_sq, lanes.peak = accel, jerk_sq, peak
    else:
        lanes.trend = trend
    lanes.objectives += cost
    lanes.done |= dist <= cfg.goal_tolerance
    return cost
