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

from dataclasses import asdict, dataclass, fields

import numpy as np

from .arm import ArmSpec, hand_components

__all__ = ["ObjectiveConfig", "Lanes", "OBS_MODES", "obs_dim", "observe", "step", "OBJECTIVE_NAMES"]

OBJECTIVE_NAMES = ("f_time", "f_distance", "f_stability")
OBS_MODES = ("paper", "joints")


@dataclass(frozen=True)
class ObjectiveConfig:
    """Termination tolerance and the weights of eq. 7."""

    goal_tolerance: float = 0.01
    """Episode ends when the hand is this close to the goal, m."""
    w_end: float = 1.0
    """Weight of the arrival speed in f_stability (dimensionless; per-step terms stay ≥ 0 for w_end ≤ 1)."""
    w_vc: float = 0.02
    """Cost of one velocity change in f_stability, m/s."""
    speed_eps: float = 1e-6
    """Speed changes below this (m/s) count as no change when counting velocity changes."""
    obs_scale: float = 0.1
    """Observations divide positions by this, m (so 10 cm reads as 1.0)."""

    def __post_init__(self) -> None:
        if self.goal_tolerance <= 0 or self.obs_scale <= 0:
            raise ValueError("goal_tolerance and obs_scale must be positive")
        if self.w_end < 0 or self.w_vc < 0 or self.speed_eps < 0:
            raise ValueError("w_end, w_vc and speed_eps must be non-negative")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "ObjectiveConfig":
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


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

    def __init__(self, **arrays: np.ndarray) -> None:
        for k, v in arrays.items():
            setattr(self, k, v)

    @classmethod
    def start(cls, spec: ArmSpec, start_q: np.ndarray, goal: np.ndarray) -> "Lanes":
        """Lanes at rest at joint angles ``start_q`` (N, 3) with targets ``goal`` (N, 3)."""
        q = np.ascontiguousarray(np.asarray(start_q, dtype=np.float64).reshape(-1, 3).T)
        goal = np.ascontiguousarray(np.asarray(goal, dtype=np.float64).reshape(-1, 3).T)
        if q.shape != goal.shape:
            raise ValueError(f"start_q and goal must hold the same number of lanes, got {q.shape[1]} and {goal.shape[1]}")
        hand = np.array(hand_components(q[0], q[1], q[2], spec))
        n = q.shape[1]
        dist = np.sqrt(((goal - hand) ** 2).sum(axis=0))
        return cls(
            q=q, goal=goal, hand=hand, delta=np.zeros((3, n)), speed=np.zeros(n), trend=np.zeros(n),
            dist=dist, start_dist=dist.copy(), steps=np.zeros(n, dtype=np.int64), done=np.zeros(n, dtype=bool),
            objectives=np.zeros((3, n)),
        )

    def __len__(self) -> int:
        return self.q.shape[1]

    def take(self, idx: np.ndarray) -> "Lanes":
        """A new :class:`Lanes` holding copies of the lanes ``idx``."""
        return Lanes(**{k: getattr(self, k)[..., idx] for k in self.__slots__})

    def put(self, idx: np.ndarray, other: "Lanes") -> None:
        """Write the lanes of ``other`` back into positions ``idx``."""
        for k in self.__slots__:
            getattr(self, k)[..., idx] = getattr(other, k)


def observe(lanes: Lanes, mode: str = "paper", cfg: ObjectiveConfig | None = None) -> np.ndarray:
    """Observations (N, obs_dim) in float64: ``(goal - hand) / obs_scale`` first."""
    cfg = cfg or ObjectiveConfig()
    err = (lanes.goal - lanes.hand) * (1.0 / cfg.obs_scale)
    if mode == "paper":
        return err.T
    if mode == "joints":
        return np.concatenate([err, np.sin(lanes.q), np.cos(lanes.q), lanes.hand * (1.0 / cfg.obs_scale)]).T
    raise ValueError(f"observation mode must be one of {OBS_MODES}, got {mode!r}")


def step(lanes: Lanes, action: np.ndarray, spec: ArmSpec, cfg: ObjectiveConfig | None = None) -> np.ndarray:
    """Advance every lane one control period, in place; returns the reward (3, N), float64.

    ``action`` has shape (N, 3) or (3, N) ... given as (N, 3), values clipped to [-1, 1] and
    scaled to joint increments of at most ``spec.max_step``; joint limits are enforced by
    clipping the angles. ``lanes.done`` is updated (terminated lanes); done lanes do not move.
    """
    cfg = cfg or ObjectiveConfig()
    act = np.asarray(action, dtype=np.float64)
    if act.ndim != 2 or act.shape[1] != 3 or act.shape[0] != len(lanes):
        raise ValueError(f"action must have shape ({len(lanes)}, 3), got {act.shape}")
    return step_components(lanes, act.T, spec, cfg)


def step_components(lanes: Lanes, act: np.ndarray, spec: ArmSpec, cfg: ObjectiveConfig) -> np.ndarray:
    """:func:`step` with the action already component-major (3, N); no checks (the evaluator's path)."""
    frozen = lanes.done.any()
    active = ~lanes.done
    lim = spec.qlim
    dq = np.clip(act, -1.0, 1.0) * spec.max_step
    if frozen:
        dq = dq * active
    q = lanes.q + dq
    np.clip(q, lim[:, :1], lim[:, 1:], out=q)
    hand = np.array(hand_components(q[0], q[1], q[2], spec))
    delta = hand - lanes.hand
    step_len = np.sqrt((delta * delta).sum(axis=0))
    jerk = delta - lanes.delta
    accel = np.sqrt((jerk * jerk).sum(axis=0)) * (1.0 / spec.dt)
    speed = step_len * (1.0 / spec.dt)
    dspeed = speed - lanes.speed
    trend = np.where(dspeed > cfg.speed_eps, 1.0, np.where(dspeed < -cfg.speed_eps, -1.0, 0.0))
    flips = (trend * lanes.trend) < 0
    err = lanes.goal - hand
    dist = np.sqrt((err * err).sum(axis=0))

    cost = np.empty((3, len(lanes)))
    cost[0] = 1.0
    cost[1] = step_len - (lanes.dist - dist)
    cost[2] = accel + cfg.w_end * dspeed + cfg.w_vc * flips
    if frozen:
        cost *= active
        delta = np.where(active, delta, lanes.delta)
        speed = np.where(active, speed, lanes.speed)
    trend = np.where(trend != 0.0, trend, lanes.trend)
    if frozen:
        trend = np.where(active, trend, lanes.trend)
    lanes.q, lanes.hand, lanes.delta, lanes.speed, lanes.trend, lanes.dist = q, hand, delta, speed, trend, dist
    lanes.objectives += cost
    lanes.steps += active
    lanes.done |= dist <= cfg.goal_tolerance
    return -cost
