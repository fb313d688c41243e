"""A clearance field: the arm's clearance to a scene, precomputed once on a joint-angle grid, read back
as a lower bound that is proven, never an estimate.

Why it is safe. The parts of the arm ([`arm_chain`][assistive_arm_gym.sim.scene.arm_chain]'s capsules and
the hand's sphere) fall into groups by how many of the leading joints move them: the shoulder's
capsule moves with none, the upper arm with joints 1 and 2, the forearm and the hand with all three.
A group's clearance ``c(q)`` (signed distance to the nearest box, less the radius) is Lipschitz: a turn
``dq_i`` of joint ``i`` moves a point of the group at most ``L_i |dq_i|``, where ``L_i`` is the length
of the chain from joint ``i``'s axis to the group's farthest point (plus the tool's length times how
fast the wrist's rule turns it), and a signed distance changes no faster than the point moves. So for
any grid vertex ``v``:

    c(q) >= c(v) - sum_i L_i |q_i - v_i|

The field stores each group's exact ``c`` at every vertex (rounded down to float32) and a lane reads
the one vertex nearest its pose: one gather a group, whatever the number of boxes. The bound is at
most ``sum_i L_i h_i`` (``h`` the cell size) below the truth, [`ClearanceField.width`][]; the grid
makes ``L_i h_i`` equal on every axis. Where a lane's bound is zero or less the step computes the
exact clearance, so a collision is decided exactly and no colliding pose is ever called free.

The fields are built on first use in a scene by a step of at least [`FIELD_MIN_LANES`][] lanes
(a few seconds, with a progress bar on a terminal) and cached in ``$ASSISTIVE_ARM_CACHE`` (default
``~/.cache/assistive_arm_gym``), ``fields/<hash of the arm and the scene>.npz``; delete the folder to
rebuild. A cache file that is corrupt, cut short, or not this arm's and scene's is rebuilt with a
warning, never used.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

try:
    import fcntl
except ImportError:  # Windows: builds are not serialised between processes
    fcntl = None  # type: ignore[assignment]

from assistive_arm_gym.sim.arm import ArmSpec
from assistive_arm_gym.sim.scene import Scene, clearance
from assistive_arm_gym.util.output_file import write_atomic

__all__ = [
    "FIELD_MIN_LANES",
    "LOOK_AGAIN_S",
    "SLACK",
    "ClearanceField",
    "FieldGroup",
    "arm_clearance",
    "cache_dir",
    "chain_groups",
    "field_for",
    "exact_group_clearance",
    "group_clearance",
    "has_field",
    "levers",
    "refine",
]

FIELD_MIN_LANES = 1024
"""A step with at least this many lanes in a scene uses (and first builds) the scene's field; fewer lanes
are computed exactly, which costs less than building a field (a single env, a short test)."""
VERTICES = {0: 1, 1: 1 << 14, 2: 1 << 20, 3: 1 << 21}
"""About how many grid vertices a group moved by that many joints gets (float32: 4 and 8 MiB for 2 and 3)."""
SLACK = 1e-5
"""Taken off every bound, m: float32 rounding of the pose and of the offsets, with room to spare."""
FORMAT = 1
"""The cache file's format; a file of another is rebuilt."""
_CHUNK = 1 << 17


@dataclass(frozen=True)
class FieldGroup:
    """The parts (indices into the clearance's parts) that the first ``joints`` joints move, with their
    Lipschitz constants ``lipschitz[joints]`` (m/rad), grid ``lo``/``step``/``shape`` and the exact clearance at
    every vertex, ``values`` (flat, float32, rounded down)."""

    parts: tuple[int, ...]
    joints: int
    lipschitz: np.ndarray
    lo: np.ndarray
    step: np.ndarray
    shape: tuple[int, ...]
    values: np.ndarray

    @property
    def width(self) -> float:
        """How far below the truth the bound may be, m (``sum_i L_i h_i``)."""
        return float((self.lipschitz * self.step).sum())

    def bound_one(self, q: Sequence[float]) -> float:
        """The group's bound ([`ClearanceField.bounds`][]) at one pose, in Python floats, less no slack: a
        planner asks for one state at a time, where the cost of a call is most of the work."""
        if self.joints == 0:
            return float(self.values[0])
        lo, inv, top, lever, strides = self._floats
        flat, margin = 0, 0.0
        for i in range(self.joints):
            t = (q[i] - lo[i]) * inv[i]
            if t != t:  # NaN
                return math.nan
            r = min(max(math.floor(t + 0.5), 0), int(top[i]))  # the vertex the compiled lookup reads
            margin += abs(t - r) * lever[i]
            flat += r * int(strides[i])
        return float(self.values[flat]) - margin

    @functools.cached_property
    def _floats(self) -> list[list[float]]:
        """[`columns`][] as Python floats, for [`bound_one`][] (a planner asks for every state)."""
        return [[float(v) for v in c] for c in self.columns()]

    def columns(self) -> tuple[np.ndarray, ...]:
        """The lookup's constants per joint, float64: ``lo``, ``1 / step``, the last vertex, ``L_i h_i``, strides."""
        strides = np.cumprod((self.shape[1:] + (1,))[::-1])[::-1][: self.joints]  # row-major
        return self.lo, 1.0 / self.step, np.array(self.shape[: self.joints]) - 1.0, self.lipschitz * self.step, strides


@dataclass(frozen=True)
class ClearanceField:
    """The clearance field of one arm in one scene: a group per number of joints that move its parts."""

    groups: tuple[FieldGroup, ...]
    key: str

    @property
    def width(self) -> float:
        """The most any group's bound may lie below its true clearance, m."""
        return max(g.width for g in self.groups)

    def bounds(self, q: np.ndarray) -> np.ndarray:
        """Each group's lower bound at each pose of ``q`` (3, N), (G, N) (m, ``q``'s dtype): at most the group's
        [`width`][FieldGroup.width] below the truth, never above it (less [`SLACK`][]; NaN for a NaN angle)."""
        from assistive_arm_gym.sim._field_kernels import lookup  # compiled with numba: imported on first use

        out = np.empty((len(self.groups), q.shape[1]), q.dtype)
        lookup(np.ascontiguousarray(q), *self.tables, SLACK, out)
        return out

    @functools.cached_property
    def tables(self) -> tuple[np.ndarray, ...]:
        """The groups packed for the compiled lookup: ``joints`` (G,), ``lo``, ``inv``, ``top``, ``lever``,
        ``strides`` (G, 3), ``offset`` (G,) into ``values``, every group's vertices one after the other."""
        g = len(self.groups)
        cols = np.zeros((5, g, 3))
        for k, grp in enumerate(self.groups):
            for c, v in enumerate(grp.columns()):
                cols[c, k, : grp.joints] = v
        offset = np.cumsum([0] + [len(grp.values) for grp in self.groups[:-1]]).astype(np.int64)
        joints = np.array([grp.joints for grp in self.groups], np.int64)
        values = np.concatenate([grp.values for grp in self.groups])
        return joints, cols[0], cols[1], cols[2], cols[3], cols[4].astype(np.int64), offset, values

    def bound_one(self, q: Sequence[float]) -> float:
        """The least of the groups' lower bounds at one pose ``q`` (3,), m ([`FieldGroup.bound_one`][])."""
        bounds = [g.bound_one(q) for g in self.groups]
        return math.nan if any(b != b for b in bounds) else min(bounds) - SLACK


def group_clearance(
    q: np.ndarray, spec: ArmSpec, scene: Scene, use_field: bool | None = None, exact_below: float = 0.0
) -> np.ndarray:
    """Each part group's clearance ([`chain_groups`][]) at each pose of ``q`` (3, N), (G, N), m.

    With the field (``use_field``; ``None``: if it is already built, in this process or the cache), its
    bounds ([`ClearanceField.bounds`][]), made exact wherever one is ``exact_below`` or less; without,
    exact. Either way never above the truth, and exact wherever a group is within ``exact_below`` of
    the scene, so a verdict ``clearance > exact_below`` is the same both ways."""
    if not (has_field(spec, scene) if use_field is None else use_field):
        return exact_group_clearance(q, spec, scene, exact_below=exact_below)
    out = field_for(spec, scene).bounds(q)
    refine(out, q, spec, scene, exact_below)
    return out


def refine(out: np.ndarray, q: np.ndarray, spec: ArmSpec, scene: Scene, exact_below: float = 0.0) -> np.ndarray:
    """Make the bounds ``out`` (G, N) at poses ``q`` (3, N) exact wherever one is ``exact_below`` or less, in
    place (only the groups and poses that need it are computed); returns which entries are exact (G, N)."""
    need = out <= exact_below
    near = np.flatnonzero(need.any(axis=0))
    exact = np.zeros(out.shape, bool)
    if len(near):
        rows = np.flatnonzero(need[:, near].any(axis=1))
        out[np.ix_(rows, near)] = exact_group_clearance(q[:, near], spec, scene, rows, exact_below)
        exact[np.ix_(rows, near)] = True
    return exact


def arm_clearance(q: np.ndarray, spec: ArmSpec, scene: Scene, exact_below: float = 0.0) -> np.ndarray:
    """The arm's clearance at each pose of ``q`` (3, N), (N,), m: the least of [`group_clearance`][]'s."""
    return group_clearance(q, spec, scene, exact_below=exact_below).min(axis=0)


def exact_group_clearance(
    q: np.ndarray,
    spec: ArmSpec,
    scene: Scene,
    rows: Sequence[int] | np.ndarray | None = None,
    exact_below: float = np.inf,
) -> np.ndarray:
    """Each part group's exact clearance at each pose of ``q`` (3, N), (G, N), m (``rows``: only those groups).
    Only their parts are solved; the parts no joint moves are solved once. A scene's cylinders and meshes
    are exact below ``exact_below``, above it their lower bound ([`clearance`][])."""
    groups = chain_groups(spec)
    rows = list(range(len(groups)) if rows is None else np.asarray(rows).tolist())
    moving = sorted({k for g in rows if groups[g][1] for k in groups[g][0]})
    per = clearance(q, spec, scene, per_box=True, parts=moving, exact_below=exact_below).min(axis=1) if moving else None
    out = np.empty((len(rows), q.shape[1]), q.dtype)
    for i, g in enumerate(rows):
        parts, joints, _ = groups[g]
        if joints == 0:
            out[i] = _still(spec, scene, q.dtype.str)[parts]
        else:
            assert per is not None
            out[i] = per[[moving.index(k) for k in parts]].min(axis=0)
    return out


@functools.lru_cache(maxsize=64)
def _still(spec: ArmSpec, scene: Scene, dtype: str) -> dict[tuple[int, ...], float]:
    """The clearance of each group no joint moves, by its parts (it is the same in every pose)."""
    q = np.zeros((3, 1), np.dtype(dtype))
    return {
        parts: float(clearance(q, spec, scene, per_box=True, parts=parts).min())
        for parts, joints, _ in chain_groups(spec)
        if joints == 0
    }


@functools.lru_cache(maxsize=64)
def chain_groups(spec: ArmSpec) -> tuple[tuple[tuple[int, ...], int, np.ndarray], ...]:
    """The parts of [`arm_chain`][assistive_arm_gym.sim.scene.arm_chain] grouped by the number of leading joints
    that move them: ``(parts, joints, lipschitz[joints])`` for each group that has parts, fewest joints
    first. Part ``k < S - 1`` is the capsule from point ``k`` to point ``k + 1``, the last the hand's sphere."""
    moved, lengths, axis_at = [0], [0.0], []  # per point: joints that move it, path length from the base
    for i, j in enumerate(spec.joints):
        axis_at.append(len(moved) - 1)  # joint i turns about the axis through the chain's point here
        if j.d:
            moved.append(i)
            lengths.append(lengths[-1] + abs(j.d))
        if j.a:
            moved.append(i + 1)
            lengths.append(lengths[-1] + abs(j.a))
    tool = np.zeros(3)
    w = spec.wrist
    if w is not None:
        moved.append(3)
        lengths.append(lengths[-1] + w.length)
        if w.level:  # its rule turns the tool back by q2 + q3: the tip moves that much more
            tool = np.array([0.0, w.length, w.length])
    parts = [(k, moved[k + 1], k + 1) for k in range(len(moved) - 1)] + [(len(moved) - 1, moved[-1], len(moved) - 1)]
    out = []
    for m in range(4):
        mine = [(k, end) for k, joints, end in parts if joints == m]
        if not mine:
            continue
        far = max(lengths[end] for _, end in mine)
        has_tool = w is not None and any(end == len(moved) - 1 for _, end in mine)
        lip = np.array([far - lengths[axis_at[i]] + (tool[i] if has_tool else 0.0) for i in range(m)])
        lip.flags.writeable = False  # shared by every caller (cached)
        out.append((tuple(k for k, _ in mine), m, lip))
    return tuple(out)


@functools.lru_cache(maxsize=64)
def levers(spec: ArmSpec) -> np.ndarray:
    """(G, 3): how far each group's points move per radian of each joint ([`chain_groups`][]' constants,
    zero for the joints that do not move it)."""
    out = np.stack([np.pad(lip, (0, 3 - len(lip))) for _, _, lip in chain_groups(spec)])
    out.flags.writeable = False  # shared by every caller (cached)
    return out


def _layout(spec: ArmSpec) -> list[tuple[tuple[int, ...], int, np.ndarray, np.ndarray, np.ndarray, tuple[int, ...]]]:
    """Each group's parts, joints, Lipschitz constants and grid (``lo``, ``step``, ``shape``)."""
    return [(parts, joints, lip, *_grid(spec, joints, lip)) for parts, joints, lip in chain_groups(spec)]


def _grid(spec: ArmSpec, joints: int, lip: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    """The grid of a group: ``L_i h_i`` the same on every axis, about `VERTICES` vertices."""
    lim = spec.qlim[:joints]
    span = lim[:, 1] - lim[:, 0]
    if joints == 0:
        return np.zeros(0), np.zeros(0), (1,)
    reach = np.maximum(lip * span, 1e-9)
    e = (np.prod(reach) / VERTICES[joints]) ** (1.0 / joints)
    shape = tuple(int(max(2, math.ceil(r / e) + 1)) for r in reach)
    return lim[:, 0].copy(), span / (np.array(shape) - 1), shape


def field_key(spec: ArmSpec, scene: Scene) -> str:
    """What a field depends on, hashed: the arm, the scene, the grid sizes and the file format."""
    what = {"arm": spec.to_dict(), "scene": scene.to_dict(), "vertices": VERTICES, "format": FORMAT}
    what["triangles"] = [m.digest for m in scene.meshes]  # a mesh file edited in place is another scene
    text = json.dumps(what, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def cache_dir() -> Path:
    """Where fields are cached: ``$ASSISTIVE_ARM_CACHE/fields``, default ``~/.cache/assistive_arm_gym/fields``."""
    return Path(os.environ.get("ASSISTIVE_ARM_CACHE") or Path.home() / ".cache" / "assistive_arm_gym") / "fields"


def build(spec: ArmSpec, scene: Scene, progress: bool | None = None) -> ClearanceField:
    """The field of ``spec`` in ``scene``, computed (float64, exact, then rounded down to float32)."""
    from tqdm.auto import tqdm

    plan = _layout(spec)
    total = sum(math.prod(shape) for *_, shape in plan)
    groups = []
    with tqdm(total=total, desc=f"clearance field of {spec.name!r} in {scene.name!r}", unit="pose", unit_scale=True,
              disable=None if progress is None else not progress, leave=False) as bar:  # fmt: skip
        for g, (parts, joints, lip, lo, step, shape) in enumerate(plan):
            n = math.prod(shape)
            values = np.empty(n, np.float32)
            axes = [lo[i] + step[i] * np.arange(shape[i]) for i in range(joints)]
            for s in range(0, n, _CHUNK):
                idx = np.unravel_index(np.arange(s, min(n, s + _CHUNK)), shape) if joints else (np.zeros(1, np.intp),)
                q = np.zeros((3, len(idx[0])))
                for i in range(joints):
                    q[i] = axes[i][idx[i]]
                exact = exact_group_clearance(q, spec, scene, [g], exact_below=-np.inf)[0]  # meshes: their bound
                values[s : s + len(exact)] = _down(exact)
                bar.update(len(exact))
            groups.append(FieldGroup(parts, joints, lip, lo, step, shape, values))
    return ClearanceField(tuple(groups), field_key(spec, scene))


def _down(x: np.ndarray) -> np.ndarray:
    """``x`` as float32, each value rounded toward minus infinity (never above the float64 value)."""
    f = x.astype(np.float32)
    return np.where(f.astype(np.float64) > x, np.nextafter(f, np.float32(-np.inf)), f)


def _save(path: Path, field: ClearanceField) -> None:
    arrays: dict[str, Any] = {"key": np.array(field.key), "format": np.array(FORMAT)}
    for n, g in enumerate(field.groups):
        arrays |= {f"g{n}_parts": np.array(g.parts, np.int64), f"g{n}_joints": np.array(g.joints), f"g{n}_lip": g.lipschitz}
        arrays |= {f"g{n}_lo": g.lo, f"g{n}_step": g.step, f"g{n}_shape": np.array(g.shape, np.int64), f"g{n}_values": g.values}
        arrays[f"g{n}_sha"] = np.array(hashlib.sha256(g.values.tobytes()).hexdigest())
    write_atomic(path, lambda f: np.savez(f, **arrays), binary=True, tag=f".{os.getpid()}")


def _load(path: Path, expect: ClearanceField) -> ClearanceField:
    """The field in ``path`` if it is exactly what `build` would give ``expect``'s groups (same key,
    parts, grid; values that hash to what was saved); ``ValueError`` saying what differs."""
    with np.load(path, allow_pickle=False) as z:
        if str(z["key"]) != expect.key or int(z["format"]) != FORMAT:
            raise ValueError("it is the field of another arm, scene or format")
        groups = []
        for n, want in enumerate(expect.groups):
            values = z[f"g{n}_values"]
            same = (
                tuple(z[f"g{n}_parts"].tolist()) == want.parts
                and int(z[f"g{n}_joints"]) == want.joints
                and tuple(z[f"g{n}_shape"].tolist()) == want.shape
                and np.array_equal(z[f"g{n}_lip"], want.lipschitz)
                and np.array_equal(z[f"g{n}_lo"], want.lo)
                and np.array_equal(z[f"g{n}_step"], want.step)
                and values.dtype == np.float32
                and values.shape == (math.prod(want.shape),)
                and str(z[f"g{n}_sha"]) == hashlib.sha256(values.tobytes()).hexdigest()
                and not np.isnan(values).any()
            )
            if not same:
                raise ValueError(f"its group {n} is not this arm's grid or its values do not match their hash")
            groups.append(FieldGroup(want.parts, want.joints, want.lipschitz, want.lo, want.step, want.shape, values))
    return ClearanceField(tuple(groups), expect.key)


_FIELDS: dict[tuple[ArmSpec, Scene], ClearanceField] = {}
_LAST: list = [(None, None, None)]
"""The last arm, scene and field asked for (every step of a run asks again), swapped as one tuple: a thread
reading it never sees one thread's arm with another's field."""


def has_field(spec: ArmSpec, scene: Scene) -> bool:
    """Whether the field of ``spec`` in ``scene`` is built: in this process, or in the cache. A file found is
    remembered; a file not found is looked for again after [`LOOK_AGAIN_S`][] (a single env's every step
    asks, and the run's workers may build the field while this process plans)."""
    last_spec, last_scene, _ = _LAST[0]
    if (last_spec is spec and last_scene is scene) or (spec, scene) in _FIELDS:
        return True
    found, when = _LOOKED.get((spec, scene), (False, -math.inf))
    if not found and time.monotonic() - when >= LOOK_AGAIN_S:
        found, when = _cache_path(field_key(spec, scene)).exists(), time.monotonic()
        _LOOKED[(spec, scene)] = (found, when)
    return found


LOOK_AGAIN_S = 1.0
"""How long [`has_field`][] trusts that a field is not in the cache, s."""
_LOOKED: dict[tuple[ArmSpec, Scene], tuple[bool, float]] = {}


def _cache_path(key: str) -> Path:
    return cache_dir() / f"{key[:32]}.npz"


def field_for(spec: ArmSpec, scene: Scene, progress: bool | None = None) -> ClearanceField:
    """The field of ``spec`` in ``scene``: from this process's memory, else the cache, else built (and cached)."""
    last_spec, last_scene, last = _LAST[0]
    if last_spec is spec and last_scene is scene:
        return last
    field = _FIELDS.get((spec, scene)) or _field(spec, scene, progress)
    _FIELDS[(spec, scene)] = field
    _LAST[0] = (spec, scene, field)
    return field


def _field(spec: ArmSpec, scene: Scene, progress: bool | None) -> ClearanceField:
    key = field_key(spec, scene)
    path = _cache_path(key)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        lock = open(path.with_suffix(".lock"), "a")  # noqa: SIM115 -- held for the build, closed below
    except OSError as exc:
        warnings.warn(f"clearance field not cached ({exc}); it is rebuilt in each new process", stacklevel=3)
        return build(spec, scene, progress)
    with lock:
        if fcntl is not None:  # another process building the same field: wait for it, then read its file
            fcntl.flock(lock, fcntl.LOCK_EX)
        field = _cached(path, spec, key)
        if field is None:
            field = build(spec, scene, progress)
            try:
                _save(path, field)
            except OSError as exc:
                warnings.warn(f"clearance field not cached ({exc}); it is rebuilt in each new process", stacklevel=3)
    return field


def _cached(path: Path, spec: ArmSpec, key: str) -> ClearanceField | None:
    """The field in the cache file ``path``, or ``None`` (with a warning if there was a file it would not use)."""
    if not path.exists():
        return None
    empty = np.zeros(0, np.float32)
    shell = ClearanceField(tuple(FieldGroup(*layout, empty) for layout in _layout(spec)), key)
    try:
        return _load(path, shell)
    except Exception as exc:  # a cut-short or foreign zip fails in many ways; none of them is trusted
        warnings.warn(f"clearance field cache {path} not used ({type(exc).__name__}: {exc}); building it again", stacklevel=4)
        return None
