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

The environment's reward is the negated vector ``-(time_t, distance_t, stability_t)``.
Lanes whose hand came within ``goal_tolerance`` of the goal are done: they stop changing
and contribute zero from then on, so their objectives stay frozen.
"""

from __future__ import annotations

import difflib
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np

from .arm import ArmSpec, hand_components
from .tasks import Workspace

__all__ = [
    "MAX_EPISODE_STEPS",
    "OBJECTIVE_NAMES",
    "OBS_MODES",
    "OBS_SCALE",
    "ObjectiveConfig",
    "ReachConfig",
    "Lanes",
    "obs_dim",
    "observe",
    "step",
    "step_components",
]

MAX_EPISODE_STEPS = 200
"""Steps before truncation (10 s at 50 ms): the env's ``register(max_episode_steps=...)``, the
vector envs and the evaluators all use this value."""
OBJECTIVE_NAMES = ("f_time", "f_distance", "f_stability")
OBS_MODES = ("paper", "joints")
OBS_SCALE = 0.1
"""Observations divide positions by this, m (so 10 cm reads as 1.0). A constant of the
observation modes, not a setting: a controller trained on one scale only works on it."""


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

    def __post_init__(self) -> None:
        if not self.goal_tolerance > 0:
            raise ValueError(f"goal_tolerance must be positive, got {self.goal_tolerance}")
        for name in ("w_end", "w_vc", "speed_eps"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be non-negative, got {getattr(self, name)}")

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
    """``"paper"`` (goal - hand, 3 values) or ``"joints"`` (12 values)."""
    spec: ArmSpec = field(default_factory=ArmSpec)
    """The arm."""
    objective: ObjectiveConfig = field(default_factory=ObjectiveConfig)
    """Goal tolerance and the weights of eq. 7."""
    workspace: Workspace = field(default_factory=Workspace)
    """Where resets without options sample start and goal."""

    def __post_init__(self) -> None:
        obs_dim(self.obs_mode)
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
        mine = {k: v for k, v in overrides.items() if k in own and not (v is None and k != "obs_mode")}
        objective = {k: v for k, v in overrides.items() if k in objective_keys}
        if objective:
            mine["objective"] = replace(mine.get("objective", base.objective), **objective)
        return replace(base, **mine) if mine else base


def obs_dim(mode: str) -> int:
    """Observation size: ``"paper"`` is goal - hand (3); ``"joints"`` adds sin q, cos q and hand (12)."""
    if mode == "paper":
        return 3
    if mode == "joints":
        return 12
    raise ValueError(f"observation mode must be one of {OBS_MODES}, got {mode!r}")


class Lanes:
    """State of N arms, component-major: vectors have shape (3, N), scalars (N,).

    Build with :meth:`start`; advance with :func:`step`. ``objectives`` (3, N) accumulates
    (f_time, f_distance, f_stability) in float64.
    """

    __slots__ = ("q", "goal", "hand", "delta", "speed", "trend", "dist", "start_dist", "steps", "done", "objectives")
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


def observe(lanes: Lanes, mode: str = "paper") -> np.ndarray:
    """Observations (N, obs_dim) in the lanes' dtype: ``(goal - hand) / OBS_SCALE`` first."""
    err = (lanes.goal - lanes.hand) * (1.0 / OBS_SCALE)
    if mode == "paper":
        return err.T
    if mode == "joints":
        return np.concatenate([err, np.sin(lanes.q), np.cos(lanes.q), lanes.hand * (1.0 / OBS_SCALE)]).T
    raise ValueError(f"observation mode must be one of {OBS_MODES}, got {mode!r}")


def step(lanes: Lanes, action: np.ndarray, spec: ArmSpec, cfg: ObjectiveConfig | None = None) -> np.ndarray:
    """Advance every lane one control period, in place; returns the reward (3, N), float64.

    ``action`` (N, 3) is clipped to [-1, 1] and scaled to joint increments of at most
    ``spec.max_step``; the joint limits are enforced by clipping the angles.
    ``lanes.done`` marks terminated lanes; done lanes do not move and earn zero.
    """
    cfg = cfg or ObjectiveConfig()
    act = np.asarray(action, dtype=np.float64)
    if act.ndim != 2 or act.shape[1] != 3 or act.shape[0] != len(lanes):
        raise ValueError(f"action must have shape ({len(lanes)}, 3), got {act.shape}")
    return -step_components(lanes, act.T.astype(lanes.q.dtype), spec, cfg)


def step_components(lanes: Lanes, act: np.ndarray, spec: ArmSpec, cfg: ObjectiveConfig) -> np.ndarray:
    """:func:`step` with a component-major action (3, N), unchecked; returns the costs (3, N).

    Costs are the per-step objective terms (the reward negated), in the lanes' dtype.
    """
    frozen = lanes.done.any()
    dtype = lanes.q.dtype
    lim = spec.qlim.astype(dtype)
    dq = np.clip(act, -1.0, 1.0)
    dq *= spec.max_step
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
    trend = (dspeed > cfg.speed_eps).view(np.int8) - (dspeed < -cfg.speed_eps).view(np.int8)
    flips = (trend * lanes.trend) < 0

    cost = np.empty((3, len(lanes)), dtype=dtype)
    cost[0] = 1.0
    np.subtract(step_len, lanes.dist, out=cost[1])
    cost[1] += dist
    # >= 0 by the triangle inequality; rounding gives -1e-17 when the hand lands on the goal.
    np.maximum(cost[1], 0.0, out=cost[1])
    np.multiply(jerk, inv_dt, out=cost[2])
    cost[2] += cfg.w_end * dspeed
    if cfg.w_vc:
        cost[2] += np.multiply(flips, cfg.w_vc, dtype=dtype)
    trend = np.where(trend != 0, trend, lanes.trend)
    if frozen:
        cost *= active
        delta = np.where(active, delta, lanes.delta)
        speed = np.where(active, speed, lanes.speed)
        trend = np.where(active, trend, lanes.trend)
        lanes.steps += active
    else:
        lanes.steps += 1
    lanes.q, lanes.hand, lanes.delta, lanes.speed, lanes.trend, lanes.dist = q, hand, delta, speed, trend, dist
    lanes.objectives += cost
    lanes.done |= dist <= cfg.goal_tolerance
    return cost
