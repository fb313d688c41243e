"""Every rollout: P weight vectors or P policies x K tasks, as lanes of one batched core.

Lanes are laid out task-major, lane ``k * P + p`` is policy (or weight vector) p on task k,
one numpy operation per stage over all of them. Lanes that reached their goal are compacted
away as the rollout runs. The population evaluator ([`evaluate_population`][], flat FFNN
weights, what the search calls) and the policy evaluator ([`evaluate_policies`][], any
[`Policy`][]: FFNN controllers, SB3 networks) share that loop and differ only in how the
actions of the working lanes are computed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np

from assistive_arm_gym.evaluation.results import Evaluation, Trajectories
from assistive_arm_gym.policies.network import FFNNArch
from assistive_arm_gym.sim import step as core
from assistive_arm_gym.sim.actions import ACTION_MODES, PRIMITIVES, check_action_mode
from assistive_arm_gym.sim.arm import ArmSpec
from assistive_arm_gym.sim.lanes import Lanes, line_features
from assistive_arm_gym.sim.objectives import ObjectiveConfig
from assistive_arm_gym.sim.scene import Scene
from assistive_arm_gym.sim.step import MAX_EPISODE_STEPS
from assistive_arm_gym.sim.tasks import Task
from assistive_arm_gym.util.limits import MAX_BATCH_BYTES, MAX_STEPS, check_count

__all__ = [
    "Policy",
    "as_policy",
    "track_plan",
    "evaluate_population",
    "evaluate_policies",
    "rollout",
]


@dataclass(frozen=True)
class Policy:
    """A named deterministic policy: ``act(obs (n, obs_dim)) -> action (n, 3)`` for ``obs_mode``,
    its actions meant for ``action_mode``."""

    name: str
    obs_mode: str
    act: Callable[[np.ndarray], np.ndarray]
    action_mode: str = "joint"
    plan: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
    """For planners: joint waypoints (N, T + 1, 3) from start angles (N, 3) to goals (N, 3); the
    evaluators then track them ([`track_plan`][]) instead of calling ``act``."""
    ffnn: tuple[FFNNArch, np.ndarray] | None = None
    """For FFNN controllers: the architecture and flat weights, so that the evaluators run all of
    them as one batched network instead of calling ``act`` per policy."""

    def __post_init__(self) -> None:
        core.obs_dim(self.obs_mode)
        check_action_mode(self.action_mode)


def as_policy(obj: Any, name: str | None = None) -> Policy:
    """``obj`` as a [`Policy`][]: a Policy itself, or anything with ``act`` and ``obs_mode``
    (and, if not ``"joint"``, ``action_mode``): an [`FFNN`][assistive_arm_gym.policies.controller.FFNN],
    a planner of [`assistive_arm_gym.evaluation.reference`][], a loaded PPO policy."""
    if isinstance(obj, Policy):
        return obj if name is None else replace(obj, name=name)
    if callable(getattr(obj, "act", None)) and isinstance(getattr(obj, "obs_mode", None), str):
        label = name or str(getattr(obj, "name", type(obj).__name__))
        plan = getattr(obj, "plan", None)
        arch = getattr(obj, "arch", None)
        ffnn = (arch, np.asarray(obj.get_flat(), dtype=np.float64)) if isinstance(arch, FFNNArch) else None
        return Policy(label, obj.obs_mode, obj.act, getattr(obj, "action_mode", "joint"), plan if callable(plan) else None, ffnn)
    raise ValueError(f"{type(obj).__name__} is not a policy: it needs act(obs) and an obs_mode")


class _Actor(Protocol):
    """Computes the actions of the working lanes and follows their compaction."""

    action_mode: str | np.ndarray

    def act(self, lanes: Lanes) -> np.ndarray:
        """Actions (3, N), component-major, for the N lanes."""
        ...

    def keep(self, mask: np.ndarray) -> None:
        """Only the lanes ``mask`` remain."""
        ...


def _lane_forward(w: tuple[np.ndarray, ...], obs: np.ndarray) -> np.ndarray:
    """Batched FFNN for per-lane weights; ``obs`` (in, N) -> action (3, N)."""
    w1, b1, w2, b2 = w  # (H, in, N), (H, N), (3, H, N), (3, N)
    h = b1.copy()
    for i in range(obs.shape[0]):
        h += w1[:, i] * obs[i]
    np.tanh(h, out=h)
    out = b2.copy()
    for j in range(h.shape[0]):
        out += w2[:, j] * h[j]
    return np.tanh(out, out=out)


class _WeightActor:
    """A batched FFNN with its own weights per lane (lane-last, so every op runs over lanes)."""

    def __init__(self, weights: tuple[np.ndarray, ...], arch: FFNNArch, spec: ArmSpec):
        self.w, self.obs_mode, self.spec = weights, arch.obs_mode, spec
        self.action_mode: str | np.ndarray = arch.action_mode

    def act(self, lanes: Lanes) -> np.ndarray:
        if isinstance(self.action_mode, str) and self.action_mode in PRIMITIVES and not np.any(lanes.steps == 0):
            return lanes.action  # the primitive runs on its first action; the network need not be asked again
        return _lane_forward(self.w, core.observe(lanes, self.obs_mode, self.spec).T)

    def keep(self, mask: np.ndarray) -> None:
        # np.take keeps the lane axis contiguous (a mask on the last axis would not), which every later step reads
        idx = np.flatnonzero(mask)
        self.w = tuple(np.take(a, idx, axis=-1) for a in self.w)


def _per_lane_weights(arch: FFNNArch, weights: np.ndarray, K: int, dtype) -> tuple[np.ndarray, ...]:
    """Weights (P, n_params) as per-lane arrays for the task-major layout (lane k * P + p), lane axis last."""
    return tuple(np.ascontiguousarray(np.tile(np.moveaxis(a, 0, -1), K)) for a in arch.unflatten(weights.astype(dtype)))


class _PolicyActor:
    """The actions of P policies' lanes (lane i belongs to policy ``i % P``).

    Policies come in three kinds, each batched over all its lanes: FFNN controllers of one
    architecture run as one network with per-lane weights; planners are planned from their
    lanes' start and track their waypoints; any other policy is called on its lanes'
    observations.
    """

    def __init__(self, policies: Sequence[Policy], lanes: Lanes, spec: ArmSpec):
        self.policies, self.spec = list(policies), spec
        P, n = len(self.policies), len(lanes)
        self.owner = np.arange(n) % P
        modes = {p.action_mode for p in self.policies}
        codes = np.array([ACTION_MODES.index(p.action_mode) for p in self.policies], dtype=np.int8)
        # one mode for all lanes (the fast path), or each lane's own
        self.action_mode: str | np.ndarray = modes.pop() if len(modes) == 1 else codes[self.owner]
        self.t = 0
        kind = np.zeros(P, dtype=np.int8)  # 0 called, 1 planned, 2 batched network (group by arch)
        # planners: every planned lane's waypoints in one array, padded with the last waypoint
        planned = [p for p, pol in enumerate(self.policies) if pol.plan is not None]
        self.planned = np.isin(self.owner, planned)
        self.plan = np.zeros((0, 1, 3))
        if planned:
            rows = []
            for p in planned:
                sel = np.flatnonzero(self.owner == p)
                start_q, goal = lanes.q[:, sel].T.astype(np.float64), lanes.goal[:, sel].T.astype(np.float64)
                rows.append((sel, np.asarray(self.policies[p].plan(start_q, goal), dtype=np.float64)))  # type: ignore[misc]
                kind[p] = 1
            length = max(r[1].shape[1] for r in rows)
            self.plan = np.empty((n, length, 3))
            for sel, w in rows:
                self.plan[sel] = np.concatenate([w, np.repeat(w[:, -1:], length - w.shape[1], axis=1)], axis=1)
        # FFNN controllers: one per-lane network per architecture
        self.nets: list[tuple[np.ndarray, tuple[np.ndarray, ...], str]] = []
        by_arch: dict[FFNNArch, list[int]] = {}
        for p, pol in enumerate(self.policies):
            if kind[p] == 0 and pol.ffnn is not None:
                by_arch.setdefault(pol.ffnn[0], []).append(p)
        for arch, members in by_arch.items():
            mask = np.isin(self.owner, members)
            flat = np.stack([self.policies[p].ffnn[1] for p in members])  # type: ignore[index]
            # lane i of the group is policy members[j] with j its index among members
            index = {p: j for j, p in enumerate(members)}
            lane_policy = np.array([index[o] for o in self.owner[mask]])
            per = tuple(a[..., lane_policy] for a in (np.moveaxis(x, 0, -1) for x in arch.unflatten(flat.astype(lanes.q.dtype))))
            self.nets.append((mask, tuple(np.ascontiguousarray(a) for a in per), arch.obs_mode))
            kind[members] = 2
        self.called = [p for p in range(P) if kind[p] == 0]

    def act(self, lanes: Lanes) -> np.ndarray:
        out = np.zeros((3, len(lanes)), dtype=lanes.q.dtype)
        if self.planned.any():
            sel = self.planned
            out[:, sel] = track_plan(self.plan[sel], self.t, lanes.q[:, sel].T, self.spec).T
        modes = {self.policies[p].obs_mode for p in self.called} | {m for _, _, m in self.nets}
        obs = {m: core.observe(lanes, m, self.spec) for m in modes}
        for mask, weights, mode in self.nets:
            if mask.any():
                out[:, mask] = _lane_forward(weights, obs[mode][mask].T)
        for p in self.called:
            pol = self.policies[p]
            rows = np.flatnonzero(self.owner == p)
            if not len(rows):
                continue
            a = np.asarray(pol.act(obs[pol.obs_mode][rows]), dtype=np.float64)
            if a.shape != (len(rows), 3) or not np.all(np.isfinite(a)):
                raise ValueError(
                    f"policy {pol.name!r} returned actions of shape {a.shape} (want ({len(rows)}, 3)) or non-finite values"
                )
            out[:, rows] = a.T
        self.t += 1
        return out

    def keep(self, mask: np.ndarray) -> None:
        self.owner = self.owner[mask]
        self.planned = self.planned[mask]
        if len(self.plan):
            self.plan = self.plan[mask]
        self.nets = [(m[mask], tuple(np.take(a, np.flatnonzero(mask[m]), axis=-1) for a in w), mode) for m, w, mode in self.nets]
        if not isinstance(self.action_mode, str):
            self.action_mode = self.action_mode[mask]


def track_plan(plan: np.ndarray, t: int, q: np.ndarray, spec: ArmSpec) -> np.ndarray:
    """Actions (N, 3) moving joint angles ``q`` (N, 3) to waypoint ``t + 1`` of ``plan`` (N, T + 1, 3)
    (the last waypoint once the plan is over): what a planner commands at step ``t``."""
    target = plan[:, min(t + 1, plan.shape[1] - 1)]
    return np.clip((target - q) / spec.max_step, -1.0, 1.0)


def _run(
    lanes: Lanes, actor: _Actor, spec: ArmSpec, cfg: ObjectiveConfig, max_steps: int, record: bool, scene: Scene | None
) -> tuple[np.ndarray, np.ndarray] | None:
    """Roll all lanes out in place; compacts finished lanes away unless recording, in which
    case it returns every step's ``q`` and ``hand``, shape (max_steps + 1, 3, N)."""
    n = len(lanes)
    ids = np.arange(n)
    work = lanes
    if record:
        qs = np.empty((max_steps + 1, 3, n))
        hands = np.empty((max_steps + 1, 3, n))
        qs[0], hands[0] = lanes.q, lanes.hand
    for t in range(max_steps):
        if len(work) == 0:
            break
        core.step_components(work, actor.act(work), spec, cfg, actor.action_mode, scene)
        if record:
            qs[t + 1], hands[t + 1] = work.q, work.hand
            continue
        n_done = int(np.count_nonzero(work.done))
        # Compact when enough lanes finished that masking them costs more than a copy.
        if n_done and (n_done * 4 >= len(work) or n_done == len(work)):
            keep = ~work.done
            lanes.put(ids[~keep], work.take(~keep))
            ids = ids[keep]
            work = work.take(keep)
            actor.keep(keep)
    if record:
        return qs, hands
    if len(work):
        lanes.put(ids, work)
    return None


LANE_BYTES = 1024
"""About what one lane's state takes (its angles, hand, goal, speeds, objective sums and their temporaries)."""


def check_batch(P: int, K: int, lane_bytes: int, max_steps: int, record: bool) -> None:
    """``ValueError`` before anything is allocated if ``P`` policies x ``K`` tasks, each lane holding
    ``lane_bytes`` (and with ``record`` every step's angles and hand), would pass
    [`MAX_BATCH_BYTES`][]; ``max_steps`` past its ceiling likewise."""
    check_count(max_steps, "max_steps", MAX_STEPS)
    per_lane = lane_bytes + LANE_BYTES + (48 * (max_steps + 1) if record else 0)
    need = P * K * per_lane
    if need > MAX_BATCH_BYTES:
        raise ValueError(
            f"{P:,} policies x {K:,} tasks would take about {need / 2**30:.1f} GiB in one evaluation, more than its "
            f"{MAX_BATCH_BYTES / 2**30:g} GiB ceiling: evaluate fewer tasks or policies at a time"
        )


def _start(tasks: Sequence[Task], P: int, spec: ArmSpec, dtype, scene: Scene | None, obs_modes: Sequence[str]) -> Lanes:
    if not tasks:
        raise ValueError("need at least one task")
    q, g = np.array([t.start_q for t in tasks], dtype=np.float64), np.array([t.goal for t in tasks], dtype=np.float64)
    # the straight-line features once per task (only an observation that needs them pays for them)
    line = line_features(q, g, spec, scene) if "joints_line" in obs_modes else None
    if line is not None:
        line = np.repeat(line, P, axis=1)
    return Lanes.start(spec, np.repeat(q, P, axis=0), np.repeat(g, P, axis=0), dtype=dtype, scene=scene, line=line)


def _finish(lanes: Lanes, recorded, P: int, K: int, spec: ArmSpec, cfg: ObjectiveConfig, max_steps: int) -> Evaluation:
    traj = None
    if recorded is not None:
        qs, hands = recorded

        def grid(x: np.ndarray) -> np.ndarray:
            return x.reshape(max_steps + 1, 3, K, P).transpose(3, 2, 0, 1).copy()

        traj = Trajectories(q=grid(qs), hand=grid(hands), steps=lanes.steps.reshape(K, P).T.copy(), dt=spec.dt)
    return Evaluation.from_lanes(lanes, P, K, cfg, trajectories=traj)


def evaluate_population(
    weights: np.ndarray,
    tasks: Sequence[Task],
    arch: FFNNArch | None = None,
    spec: ArmSpec | None = None,
    cfg: ObjectiveConfig | None = None,
    max_steps: int = MAX_EPISODE_STEPS,
    dtype=np.float32,
    record: bool = False,
    scene: Scene | None = None,
) -> Evaluation:
    """Evaluate flat weight vectors ``weights`` (P, n_params) on every task, all at once.

    ``dtype=np.float32`` is the fast path the search uses: it agrees with float64 to ~1e-5
    relative for smooth controllers, but closed-loop control amplifies its rounding, and a
    near bang-bang controller chattering on a task it misses can end on a visibly different
    path (tests/evaluation/test_evaluator.py measures this). ``np.float64`` reproduces
    ``gymnasium.make`` rollouts to ~1e-13 (1e-7 for such controllers) and is what run
    directories report. ``record=True`` also returns every step's joint angles and hand. In a
    ``scene`` every step checks every lane's clearance ([`assistive_arm_gym.sim.step.step`][]).
    """
    arch = arch or FFNNArch()
    spec = spec or ArmSpec()
    cfg = cfg or ObjectiveConfig()
    weights = np.asarray(weights, dtype=np.float64)
    if weights.ndim != 2 or weights.shape[1] != arch.n_params:
        raise ValueError(f"weights must have shape (P, {arch.n_params}) for {arch}, got {weights.shape}")
    if not np.all(np.isfinite(weights)):
        raise ValueError("weights must be finite")
    P, K = weights.shape[0], len(tasks)
    check_batch(P, K, arch.n_params * np.dtype(dtype).itemsize, max_steps, record)
    lanes = _start(tasks, P, spec, dtype, scene, [arch.obs_mode])
    # Per-lane weights, lane-last so every numpy op runs over a long contiguous axis.
    per_lane = _per_lane_weights(arch, weights, K, dtype)
    recorded = _run(lanes, _WeightActor(per_lane, arch, spec), spec, cfg, max_steps, record, scene)
    return _finish(lanes, recorded, P, K, spec, cfg, max_steps)


def evaluate_policies(
    policies: Sequence[Any],
    tasks: Sequence[Task],
    spec: ArmSpec | None = None,
    cfg: ObjectiveConfig | None = None,
    max_steps: int = MAX_EPISODE_STEPS,
    record: bool = False,
    scene: Scene | None = None,
) -> Evaluation:
    """Every policy on every task, float64: the same numbers ``gymnasium.make`` gives.

    ``policies`` are [`Policy`][] objects or anything [`as_policy`][] takes. Each step
    every policy acts on its working lanes' observations, then one core step advances all
    lanes. Returns the same [`Evaluation`][] as [`evaluate_population`][].
    """
    spec = spec or ArmSpec()
    cfg = cfg or ObjectiveConfig()
    pols = [as_policy(p) for p in policies]
    if not pols:
        raise ValueError("need at least one policy")
    P, K = len(pols), len(tasks)
    per_lane = max((8 * p.ffnn[0].n_params for p in pols if p.ffnn is not None), default=0)  # FFNNs run per lane
    check_batch(P, K, per_lane, max_steps, record)
    lanes = _start(tasks, P, spec, np.float64, scene, [p.obs_mode for p in pols])
    recorded = _run(lanes, _PolicyActor(pols, lanes, spec), spec, cfg, max_steps, record, scene)
    return _finish(lanes, recorded, P, K, spec, cfg, max_steps)


def rollout(
    controller: Any,
    task: Task,
    spec: ArmSpec | None = None,
    cfg: ObjectiveConfig | None = None,
    max_steps: int = MAX_EPISODE_STEPS,
    scene: Scene | None = None,
) -> tuple[Evaluation, np.ndarray, np.ndarray]:
    """One controller or policy on one task, float64, recorded.

    Returns the evaluation and the trajectory ``q`` and ``hand`` of shape (steps + 1, 3),
    cut at the step where the episode ended. An FFNN runs through the population evaluator
    (its weights), anything else through [`evaluate_policies`][].
    """
    if hasattr(controller, "get_flat") and hasattr(controller, "arch"):
        ev = evaluate_population(
            controller.get_flat()[None], [task], controller.arch, spec, cfg, max_steps, dtype=np.float64, record=True, scene=scene
        )
    else:
        ev = evaluate_policies([controller], [task], spec, cfg, max_steps, record=True, scene=scene)
    assert ev.trajectories is not None
    n = int(ev.trajectories.steps[0, 0])
    return ev, ev.trajectories.q[0, 0, : n + 1], ev.trajectories.hand[0, 0, : n + 1]
