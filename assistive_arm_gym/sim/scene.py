"""A scene: named boxes, spheres and capsules the arm must not touch, and the clearance of the arm's links to them.

A scene file (TOML, metres and radians in the arm's frame):

    name = "table"                   # optional, what the scene is called
    [[boxes]]                        # one table per box
    name = "table"
    center = [0.15, 0.55, -0.76]     # the box's centre
    size = [1.2, 0.8, 0.68]          # full edge lengths
    yaw = 0.0                        # rotation about z (optional, default 0)
    [[spheres]]                      # one table per sphere (a head)
    name = "head"
    center = [0.55, 0.1, 0.05]
    radius = 0.1
    [[capsules]]                     # one table per capsule: the points within radius of a segment (a torso, an arm)
    name = "torso"
    a = [0.6, 0.1, -0.45]            # the segment's ends
    b = [0.6, 0.1, -0.1]
    radius = 0.17
    [[cylinders]]                    # one table per cylinder: the disc of radius about a, swept to b (a leg)
    name = "leg"
    a = [0.3, 0.5, -1.1]
    b = [0.3, 0.5, -0.42]
    radius = 0.03
    [[meshes]]                       # one table per triangle mesh (STL, OBJ, PLY; watertight)
    name = "tray"
    file = "tray_table.stl"          # relative to the scene file
    pose = [0.3, 0.2, -0.4, 0, 0, 0] # optional: x, y, z (m), then roll, pitch, yaw (rad), applied after scale
    scale = 0.001                    # optional: a number or [sx, sy, sz] (a file in mm: 0.001)

The arm is a chain of capsules, one along each non-zero part of each D-H row (``d`` along the
previous z axis, then ``a`` along the new x axis), of the joint's radius, and a sphere at the
hand ([`ArmSpec.link_radii`][],
[`hand_sphere`][ArmSpec.hand_sphere]); an arm with a wrist has one more, its tool,
from the wrist centre to the tip at the wrist's angle. A lane's **clearance** is the signed
distance from its arm to the nearest box: positive is free, zero or less a collision.

The distance from a segment ``x(t) = A + t D`` (t in [0, 1]) to an axis-aligned box of half
sizes ``h``: ``f(t) = |x(t) - clip(x(t), -h, h)|^2`` is convex with the nondecreasing derivative
``2 D . (x - clip(x))``, linear between the six points where a coordinate crosses a face. Where
that derivative has one sign along the whole segment the nearest point is an end (most pairs);
elsewhere its zero lies between two of those points and is interpolated there, exactly. Inside a
box (a collision) the depth, ``min_t max_i(|x_i(t)| - h_i)``, is exact: the least of that convex
piecewise-linear function at the ends and where two of its six lines cross. Every lane and pair is
solved at once in numpy. A sphere or a capsule is a segment too (of length zero for a sphere): the
distance between two segments has a closed form (the nearest points of the two lines, clamped to the
segments), less both radii, which inside is minus the depth along the line between the nearest points.
Cylinders and meshes are triangles ([`assistive_arm_gym.sim.mesh`][]: a cylinder is the prism of 64
sides that holds it).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from assistive_arm_gym.sim.arm import LINK_RADIUS, ArmSpec, wrist_angle
from assistive_arm_gym.sim.box_distance import chain_box_distance, segment_box_distance
from assistive_arm_gym.sim.mesh import Mesh, checked_mesh, cylinder_mesh, load_mesh, mesh_clearance, segment_distance
from assistive_arm_gym.sim.urdf_geometry import urdf_collisions
from assistive_arm_gym.util.input_file import MIB, read_input
from assistive_arm_gym.util.strict import check_keys, check_name, finite_number, parse_toml, toml_str

__all__ = [
    "Box",
    "Capsule",
    "Mesh",
    "Scene",
    "Sphere",
    "arm_chain",
    "arm_segments",
    "check_free",
    "clearance",
    "nearest",
    "segment_names",
]

MAX_BOXES = 64
"""A scene holds at most this many shapes (boxes, spheres and capsules together)."""
MIN_EDGE = 1e-3
"""The smallest edge a box may have, m: a thinner box is degenerate (a typo, not furniture)."""
MAX_EXTENT = 100.0
"""No coordinate or edge may exceed this, m: the arm's world is a room, not a planet."""


@dataclass(frozen=True)
class Box:
    """A box: its ``name``, ``center`` (m), full edge lengths ``size`` (m) and ``yaw`` about z (rad)."""

    name: str
    center: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float = 0.0

    def __post_init__(self) -> None:
        check_name(self.name, "a box's name")
        where = f"box {self.name!r}"
        object.__setattr__(self, "center", _vector(self.center, f"{where} center"))
        object.__setattr__(self, "size", _vector(self.size, f"{where} size"))
        object.__setattr__(self, "yaw", finite_number(self.yaw, f"{where} yaw"))
        if min(self.size) < MIN_EDGE:
            raise ValueError(f"{where}: every edge of size must be at least {MIN_EDGE * 1000:g} mm, got {list(self.size)} m")
        if max(map(abs, self.center + self.size)) > MAX_EXTENT:
            raise ValueError(
                f"{where}: center and size must lie within {MAX_EXTENT:g} m, got {list(self.center)}, {list(self.size)}"
            )

    @property
    def half(self) -> np.ndarray:
        """Half edge lengths, (3,), m."""
        return np.asarray(self.size) / 2.0


@dataclass(frozen=True)
class Capsule:
    """A capsule: the points within ``radius`` (m) of the segment ``a`` -> ``b`` (m): a person's torso, an arm."""

    name: str
    a: tuple[float, float, float]
    b: tuple[float, float, float]
    radius: float

    def __post_init__(self) -> None:
        check_name(self.name, f"a {self.kind}'s name")
        where = f"{self.kind} {self.name!r}"
        object.__setattr__(self, "a", _vector(self.a, f"{where} {'center' if self.kind == 'sphere' else 'a'}"))
        object.__setattr__(self, "b", _vector(self.b, f"{where} {'center' if self.kind == 'sphere' else 'b'}"))
        object.__setattr__(self, "radius", finite_number(self.radius, f"{where} radius"))
        if not MIN_EDGE <= self.radius <= MAX_EXTENT:
            raise ValueError(f"{where}: radius must be {MIN_EDGE * 1000:g} mm to {MAX_EXTENT:g} m, got {self.radius!r} m")
        if max(map(abs, self.a + self.b)) > MAX_EXTENT:
            raise ValueError(f"{where}: its points must lie within {MAX_EXTENT:g} m, got {list(self.a)}, {list(self.b)}")

    kind = "capsule"

    def to_dict(self) -> dict:
        return {"name": self.name, "a": list(self.a), "b": list(self.b), "radius": self.radius}


@dataclass(frozen=True)
class Sphere(Capsule):
    """A sphere of ``radius`` (m) about ``center`` (m): a capsule of length zero (a head)."""

    def __init__(self, name: str, center: Any, radius: float) -> None:
        super().__init__(name, center, center, radius)

    kind = "sphere"

    @property
    def center(self) -> tuple[float, float, float]:
        return self.a

    def to_dict(self) -> dict:
        return {"name": self.name, "center": list(self.a), "radius": self.radius}


_Table = tuple[Callable[..., Any], tuple[str, ...], tuple[str, ...]]
_SHAPES: dict[str, _Table] = {"boxes": (Box, ("name", "center", "size"), ("yaw",)),
           "spheres": (Sphere, ("name", "center", "radius"), ()),
           "capsules": (Capsule, ("name", "a", "b", "radius"), ()),
           "cylinders": (cylinder_mesh, ("name", "a", "b", "radius"), ()),
           "meshes": (load_mesh, ("name", "file"), ("pose", "scale"))}  # fmt: skip
"""A scene file's tables: what makes each row, its keys and its optional keys (cylinders and meshes become [`Mesh`][])."""
_KINDS = {"boxes": Box, "spheres": Sphere, "capsules": Capsule, "meshes": Mesh}


@dataclass(frozen=True)
class Scene:
    """The shapes around the arm (a table, the robot's torso, a seated person): frozen, from a file or built in code."""

    boxes: tuple[Box, ...] = field(default_factory=tuple)
    name: str = "scene"
    spheres: tuple[Sphere, ...] = field(default_factory=tuple)
    capsules: tuple[Capsule, ...] = field(default_factory=tuple)
    meshes: tuple[Mesh, ...] = field(default_factory=tuple)
    """Cylinders and triangle meshes ([`mesh`][])."""
    urdf: str = ""
    """The URDF file the shapes are the collision geometry of ([`from_urdf`][]), or empty."""

    def __post_init__(self) -> None:
        for key, kind in _KINDS.items():
            shapes = tuple(getattr(self, key))
            if not all(isinstance(b, kind) for b in shapes) or (kind is Capsule and any(isinstance(b, Sphere) for b in shapes)):
                raise ValueError(f"Scene.{key} must be {kind.__name__} values")
            object.__setattr__(self, key, shapes)
        n = len(self.shapes)
        if not 1 <= n <= MAX_BOXES:
            raise ValueError(f"a scene holds 1 to {MAX_BOXES} shapes (boxes, spheres, capsules, cylinders, meshes), got {n}")
        names = [b.name for b in self.shapes]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"shape names must differ; {twice[0]!r} is given twice")
        check_name(self.name, "Scene.name")

    @property
    def shapes(self) -> tuple[Box | Capsule | Mesh, ...]:
        """Every shape: boxes, spheres, capsules, then cylinders and meshes: the order of [`clearance`][]'s ``per_box``."""
        return (*self.boxes, *self.spheres, *self.capsules, *self.meshes)

    @property
    def rounds(self) -> tuple[Capsule, ...]:
        """The spheres and capsules: segments with a radius."""
        return (*self.spheres, *self.capsules)

    def describe(self, i: int) -> str:
        """Shape ``i`` of [`shapes`][] for a message: ``"box 'table'"``, ``"sphere 'head'"``, ``"mesh 'tray'"``."""
        shape = self.shapes[i]
        return f"{'box' if isinstance(shape, Box) else shape.kind} {shape.name!r}"

    def to_dict(self) -> dict:
        out: dict[str, Any] = {"name": self.name}
        if self.urdf:
            return out | {"urdf": self.urdf}
        if self.boxes or not (self.spheres or self.capsules or self.meshes):
            out["boxes"] = [{"name": b.name, "center": list(b.center), "size": list(b.size), "yaw": b.yaw} for b in self.boxes]
        for key, rows in (("spheres", self.spheres), ("capsules", self.capsules)):
            if rows:
                out[key] = [b.to_dict() for b in rows]
        for key, kind in (("cylinders", "cylinder"), ("meshes", "mesh")):
            made = [m.to_dict() for m in self.meshes if m.kind == kind]
            if made:
                out[key] = made
        return out

    @classmethod
    def from_dict(cls, data: Any, base: Path | None = None) -> Scene:
        """The scene of `to_dict` or of a parsed scene file (mesh files relative to ``base``);
        ``ValueError`` saying what is wrong."""
        if not isinstance(data, dict):
            raise ValueError("a scene is a table with [[boxes]], [[spheres]], [[capsules]], [[cylinders]] or [[meshes]]")
        check_keys(data, {"name", "urdf", *_SHAPES}, "scene")
        if "urdf" in data:
            check_keys(data, {"name", "urdf"}, "a scene from a URDF")
            if not isinstance(data["urdf"], str):
                raise ValueError(f"urdf must be a file name, got {data['urdf']!r:.40}")
            path = Path(data["urdf"]) if base is None else base / data["urdf"]
            return cls.from_urdf(path, name=data.get("name"))
        found: dict[str, list] = {}
        for key, (kind, needed, optional) in _SHAPES.items():
            rows = data.get(key, [])
            what = {"boxes": "box", "meshes": "mesh"}.get(key, key[:-1])
            if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
                raise ValueError(f"[[{key}]] must be tables ({', '.join(needed + optional)})")
            found[key] = []
            for i, r in enumerate(rows, 1):
                check_keys(r, set(needed + optional), f"{what} {i}")
                missing = [k for k in needed if k not in r]
                if missing:
                    raise ValueError(f"{what} {i}: missing {missing[0]!r}")
                if key in ("cylinders", "meshes"):
                    check_name(r["name"], f"a {what}'s name")
                found[key].append(kind(**r, base=base) if key == "meshes" else kind(**r))
        if not any(found.values()):
            raise ValueError("a scene needs one or more [[boxes]], [[spheres]], [[capsules]], [[cylinders]] or [[meshes]] tables")
        return cls(
            boxes=tuple(found["boxes"]),
            name=data.get("name", "scene"),
            spheres=tuple(found["spheres"]),
            capsules=tuple(found["capsules"]),
            meshes=tuple(found["cylinders"] + found["meshes"]),
        )

    @classmethod
    def from_file(cls, path: str | Path) -> Scene:
        """The scene of a TOML scene file; ``ValueError`` naming the file and what is wrong."""
        path = Path(path)
        try:
            raw = read_input(path, "scene file", MIB)
        except FileNotFoundError as exc:
            raise ValueError(str(exc)) from None
        try:
            return cls.from_dict(parse_toml(raw.decode("utf-8")), base=path.parent)
        except (ValueError, UnicodeDecodeError) as exc:
            raise ValueError(f"{path}: {exc}") from None

    @classmethod
    def from_urdf(cls, path: str | Path, name: str | None = None) -> Scene:
        """The collision geometry of a URDF as a scene (every link's ``<collision>`` boxes, spheres, cylinders
        and meshes, placed by the joints' origins at zero angles, in the root link's frame, which is taken
        as the arm's); ``ValueError`` in one line saying what does not fit. A box turned other than about z
        becomes a mesh of its 12 triangles."""
        path = Path(path)
        try:
            robot, rows = urdf_collisions(path)
            shapes = [checked_mesh(*row[1:]) if row[0] == "triangles" else _SHAPES[row[0]][0](**row[1]) for row in rows]
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None
        if not shapes:
            raise ValueError(f"{path}: no <collision> geometry to make a scene of")
        kinds: dict[type, list] = {Box: [], Sphere: [], Mesh: []}
        for shape in shapes:
            kinds[type(shape)].append(shape)
        return cls(tuple(kinds[Box]), name or robot, tuple(kinds[Sphere]), (), tuple(kinds[Mesh]), str(path.resolve()))

    def to_file(self, path: str | Path) -> Path:
        """Write the scene as a TOML file [`from_file`][] reads back to this scene."""
        lines = [f"name = {toml_str(self.name)}"]
        for key, rows in self.to_dict().items():
            if key == "name":
                continue
            for d in rows:
                lines += ["", f"[[{key}]]", f"name = {toml_str(d.pop('name'))}"]
                lines += [f"{k} = {_toml_value(v)}" for k, v in d.items()]
        path = Path(path)
        path.write_text("\n".join(lines) + "\n")
        return path


def _toml_value(v: Any) -> str:
    if isinstance(v, list):
        return f"[{', '.join(map(repr, v))}]"
    return toml_str(v) if isinstance(v, str) else repr(v)


def arm_chain(q: np.ndarray, spec: ArmSpec) -> tuple[list[np.ndarray], np.ndarray]:
    """The arm as a polyline for component-major joint angles ``q`` (3, N): its points, base to hand, each
    (3, N) -- or (3, 1) where no joint moves it -- and the radii (S,) of the capsules between consecutive
    points followed by the hand's sphere. One capsule per non-zero ``d`` and per non-zero ``a`` of each
    D-H row, in the order the chain visits them."""
    n = q.shape[1]
    dtype = q.dtype
    axes = [np.eye(3, dtype=dtype)[:, k : k + 1] for k in range(3)]  # the frame's x, y, z in the base frame
    o = np.zeros((3, 1), dtype=dtype)
    points, radii = [o], []
    link_radii = spec.link_radii
    for i, j in enumerate(spec.joints):
        if j.d:
            o = o + j.d * axes[2]
            points.append(o)
            radii.append(link_radii[i])
        th = q[i] + j.offset
        c, s = np.cos(th), np.sin(th)
        ca, sa = math.cos(j.alpha), math.sin(j.alpha)
        x_axis = axes[0] * c + axes[1] * s
        if j.a:
            o = o + j.a * x_axis
            points.append(o)
            radii.append(link_radii[i])
        y_axis = axes[1] * c - axes[0] * s
        axes = [x_axis, y_axis * ca + axes[2] * sa, axes[2] * ca - y_axis * sa]
    w = spec.wrist
    if w is not None:  # the tool: Rz(θ4 + offset) Tx(length) after joint 3's frame
        th = wrist_angle(q.T, spec).astype(dtype) + w.offset
        points.append(o + w.length * (axes[0] * np.cos(th) + axes[1] * np.sin(th)))
        radii.append(LINK_RADIUS if w.radius is None else w.radius)
    points[-1] = np.broadcast_to(points[-1], (3, n))
    return points, np.array(radii + [spec.hand_sphere], dtype=np.float64)


def arm_segments(q: np.ndarray, spec: ArmSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """[`arm_chain`][] as segments: starts and ends (S, 3, N), the last the hand's sphere (start = end), and radii (S,)."""
    points, radii = arm_chain(q, spec)
    shape = (3, q.shape[1])
    full = [np.broadcast_to(p, shape) for p in points]
    return np.stack(full), np.stack(full[1:] + full[-1:]), radii


def segment_names(spec: ArmSpec) -> list[str]:
    """What each of [`arm_segments`][]' segments is, for messages: the joint's name (and which part of
    its row, where it has two), then ``"hand"``."""
    out = []
    for i, j in enumerate(spec.joints):
        name = j.name or f"joint {i + 1}"
        parts = [p for p, v in (("d", j.d), ("a", j.a)) if v]
        out += [f"{name} ({p})" if len(parts) == 2 else name for p in parts]
    if spec.wrist is not None:
        out.append(f"{spec.wrist.name} tool")
    return out + ["hand"]


def nearest(q: np.ndarray, spec: ArmSpec, scene: Scene) -> tuple[float, str, str]:
    """The clearance of one pose ``q`` (3,), which part of the arm and which shape are nearest (``"box 'table'"``)."""
    per = clearance(np.asarray(q, dtype=np.float64).reshape(3, 1), spec, scene, per_box=True)[..., 0]
    s, b = np.unravel_index(int(np.argmin(per)), per.shape)
    return float(per[s, b]), segment_names(spec)[s], scene.describe(int(b))


def check_free(start_q: np.ndarray, goal: np.ndarray, spec: ArmSpec, scene: Scene) -> None:
    """``ValueError`` if the arm at ``start_q`` touches the scene, or the hand's sphere at ``goal`` does."""
    clear, part, shape = nearest(start_q, spec, scene)
    if clear <= 0:
        raise ValueError(f"the start pose puts the {part} {-clear * 1000:.1f} mm into {shape}")
    g = np.asarray(goal, dtype=np.float64).reshape(3, 1)
    into = [
        float(segment_box_distance(_to_box(g, b, np.float64), _to_box(g, b, np.float64), b.half[:, None])[0]) for b in scene.boxes
    ]
    into += [float(segment_distance(g, g, np.array(r.a)[:, None], np.array(r.b)[:, None])[0]) - r.radius for r in scene.rounds]
    into += [float(mesh_clearance(g, g, 0.0, m)[0]) for m in scene.meshes]
    for i, d in enumerate(into):
        if d - spec.hand_sphere <= 0:
            raise ValueError(f"the goal puts the hand {-(d - spec.hand_sphere) * 1000:.1f} mm into {scene.describe(i)}")


def clearance(
    q: np.ndarray,
    spec: ArmSpec,
    scene: Scene,
    per_box: bool = False,
    exact_below: float = np.inf,
    parts: Sequence[int] | None = None,
) -> np.ndarray:
    """Each lane's clearance (N,), m, for component-major joint angles ``q`` (3, N): the signed distance
    from the arm's nearest capsule or hand sphere to the nearest box (``per_box``: (S, B, N), every
    part of [`arm_chain`][] against every box; ``parts``: only those parts, in that order).

    Boxes (compiled, [`chain_box_distance`][assistive_arm_gym.sim.box_distance.chain_box_distance]),
    spheres and capsules are exact. Cylinders and meshes are exact below ``exact_below``, their grid's
    lower bound above it ([`mesh_clearance`][]; ``-inf``: the bound everywhere, which costs one gather a
    point)."""
    points, radii = arm_chain(q, spec)
    n, dtype = q.shape[1], q.dtype
    which = np.arange(len(radii)) if parts is None else np.asarray(parts, dtype=np.intp)
    s_parts, n_boxes, rounds = len(which), len(scene.boxes), scene.rounds
    out = np.empty((s_parts, n_boxes + len(rounds) + len(scene.meshes), n), dtype)
    rad = radii[which, None, None]  # (S, 1, 1), float64 as it always was: float32 lanes round once, at the end
    chain = np.stack([np.broadcast_to(p, (3, n)) for p in points], axis=1)  # (3, K, N)
    if n_boxes:
        out[:, :n_boxes] = _box_clearance(chain, which, rad, scene.boxes, dtype)
    if rounds:  # spheres and capsules: segment to segment, less both radii
        ends = np.concatenate([chain[:, 1:], chain[:, -1:]], axis=1)[:, which, None]  # (3, S, 1, N)
        starts = chain[:, which, None]
        c = np.array([r.a for r in rounds], dtype).T[:, None, :, None]  # (3, 1, O, 1)
        d = np.array([r.b for r in rounds], dtype).T[:, None, :, None]
        out[:, n_boxes : n_boxes + len(rounds)] = (
            segment_distance(starts, ends, c, d) - rad - np.array([r.radius for r in rounds])[None, :, None]
        )
    if scene.meshes:
        ends = np.concatenate([chain[:, 1:], chain[:, -1:]], axis=1)
        for i, k in enumerate(which):
            for j, mesh in enumerate(scene.meshes, n_boxes + len(rounds)):
                out[i, j] = mesh_clearance(chain[:, k], ends[:, k], radii[k], mesh, exact_below)
    return out if per_box else out.min(axis=(0, 1))


def _box_clearance(chain, which, rad, boxes, dtype) -> np.ndarray:
    """The parts ``which`` of the chain (3, K, N) against each box, (S, B, N): see [`clearance`][]."""
    centre = np.array([b.center for b in boxes], np.float64)
    half = np.array([b.half for b in boxes], np.float64)
    return chain_box_distance(chain, which, rad.ravel(), centre, half, np.array([b.yaw for b in boxes]), dtype)


def _to_box(p: np.ndarray, box: Box, dtype) -> np.ndarray:
    """Points (3, N) in the frame of ``box``."""
    rel = p - np.asarray(box.center, dtype=dtype)[:, None]
    if not box.yaw:
        return rel
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    return np.stack([c * rel[0] + s * rel[1], c * rel[1] - s * rel[0], rel[2]])


def _vector(v: Any, where: str) -> tuple[float, float, float]:
    if not isinstance(v, (list, tuple, np.ndarray)) or len(v) != 3:
        raise ValueError(f"{where} must be 3 numbers [x, y, z] in m, got {v!r:.80}")
    x, y, z = (finite_number(e, f"{where}[{i}]") for i, e in enumerate(v))
    return (x, y, z)
