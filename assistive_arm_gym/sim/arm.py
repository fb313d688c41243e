"""The paper's 3-DOF arm: a frozen D-H spec and pure, batched kinematics.

All functions take joint angles ``q[..., 3]`` (rad) or hand positions ``hand[..., 3]`` (m)
and broadcast over the leading axes. Nothing here holds state. An arm may carry a [`Wrist`][]:
a pitch joint after the three and a tool beyond it, its angle set by a rule (``level``: the tool
keeps its pitch), so ``q`` stays three angles and the hand is the tool's tip.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from assistive_arm_gym.sim.armfile import read_arm_file, read_urdf, write_arm_file, write_urdf
from assistive_arm_gym.util.strict import check_name

__all__ = [
    "HAND_RADIUS",
    "LINK_RADIUS",
    "LIMIT_RAD",
    "MAX_LINK_M",
    "MAX_JOINT_SPEED",
    "DT_RANGE",
    "DHJoint",
    "Wrist",
    "ArmSpec",
    "forward_kinematics",
    "joint_frames",
    "hand_components",
    "jacobian",
    "jacobian_components",
    "wrist_angle",
]


LINK_RADIUS = 0.03
"""A link's capsule radius when its arm file gives none, m (a 6 cm thick arm, the paper's robot's size)."""
HAND_RADIUS = 0.04
"""The hand's sphere radius when the arm file gives none, m (a hand around a glass)."""


@dataclass(frozen=True)
class DHJoint:
    """One standard Denavit-Hartenberg row, ``A = Rz(theta + offset) Tz(d) Tx(a) Rx(alpha)``.

    Lengths in metres, angles in radians; ``qlim`` are the joint limits of ``theta``.
    """

    a: float
    d: float
    alpha: float
    offset: float = 0.0
    qlim: tuple[float, float] = (-np.pi, np.pi)
    name: str = ""
    radius: float | None = None
    """The link's capsule radius for collision checks, m (``None``: [`LINK_RADIUS`][])."""


@dataclass(frozen=True)
class Wrist:
    """A wrist pitch joint after the three reach joints, and a tool of ``length`` beyond it.

    Its D-H row is ``Rz(θ4 + offset) Tx(length)`` (α = 0, d = 0: it pitches in the plane of joints 2
    and 3), θ4 the wrist's angle. Nothing commands it: a rule sets it from the three joints. With
    ``level`` the tool keeps the elevation ``pitch`` (rad above the horizontal, the same for any pose:
    a cup carried level), so ``θ4 = sgn(α1)·pitch - (θ2 + θ3 + offsets)`` ([`wrist_angle`][]);
    without, the wrist is held at the angle ``pitch`` and the tool turns with the forearm. ``qlim``
    are the wrist's limits (rad); [`assistive_arm_gym.sim.wrist.wrist_angles`][] says where a motion
    leaves them, or exceeds ``max_speed`` (rad/s; ``None``: not checked). ``radius`` is the tool's
    capsule for collision checks, m (``None``: [`LINK_RADIUS`][]).
    """

    length: float
    pitch: float = 0.0
    qlim: tuple[float, float] = (-np.pi / 2, np.pi / 2)
    level: bool = True
    offset: float = 0.0
    name: str = "wrist"
    max_speed: float | None = None
    radius: float | None = None

    def __post_init__(self) -> None:
        values = (self.length, self.pitch, self.offset, *self.qlim)
        if len(self.qlim) != 2 or not all(_is_number(v) and np.isfinite(v) for v in values):
            raise ValueError(f"wrist: length, pitch, offset and both limits must be finite numbers, got {values}")
        if not 0 < self.length <= 2.0:
            raise ValueError(f"wrist: length must be in (0, 2] m (the wrist axis to the tool's tip), got {self.length!r}")
        lo, hi = self.qlim
        if not lo < hi:
            raise ValueError(f"wrist: qlim [{lo:g}, {hi:g}] rad must have lower < upper")
        if not isinstance(self.level, bool):
            raise ValueError(f"wrist: level must be true or false, got {self.level!r}")
        check_name(self.name, "wrist: name")
        if self.max_speed is not None and not (_is_number(self.max_speed) and 0 < self.max_speed < np.inf):
            raise ValueError(f"wrist: max_speed must be a positive finite number, rad/s, got {self.max_speed!r:.80}")
        if self.radius is not None and not (_is_number(self.radius) and 0 < self.radius <= 0.5):
            raise ValueError(f"wrist: radius must be a number in (0, 0.5] m, got {self.radius!r:.80}")


def _paper_joints() -> tuple[DHJoint, ...]:
    return (
        DHJoint(a=0.0, d=-0.06, alpha=np.pi / 2, qlim=(np.deg2rad(-100.0), np.deg2rad(100.0)), name="shoulder"),
        DHJoint(a=0.28, d=0.0, alpha=0.0, qlim=(np.deg2rad(-135.0), np.deg2rad(100.0)), name="upper_arm"),
        DHJoint(a=0.26, d=0.0, alpha=0.0, qlim=(np.deg2rad(-150.0), np.deg2rad(150.0)), name="lower_arm"),
    )


LIMIT_RAD = 2 * np.pi
"""Joint limits lie within ±this, rad."""
MAX_LINK_M = 10.0
"""A D-H row's ``a`` and ``d`` are at most this long, m."""
MAX_JOINT_SPEED = 100.0
"""Joint speed limits are at most this, rad/s."""
DT_RANGE = (1e-3, 1.0)
"""The control period's range, s: below 1 ms the rollouts' arrays grow past any memory (a motion of
an hour would be millions of steps), above 1 s it is not control."""


@dataclass(frozen=True)
class ArmSpec:
    """The arm of the paper (Table 1), in SI units.

    Structure (Table 1): joint 1 (shoulder, θ1) turns about the vertical axis z0 with
    α1 = 90°; joints 2 and 3 (upper arm θ2, lower arm θ3) pitch in one plane with links
    ``a2`` and ``a3``. The hand position is (eq. 1):

        x = cos θ1 (a2 cos θ2 + a3 cos(θ2+θ3))
        y = sin θ1 (a2 cos θ2 + a3 cos(θ2+θ3))
        z = d1 + a2 sin θ2 + a3 sin(θ2+θ3)

    The frame is the paper's shoulder frame, z up; the arm hangs at z < 0.

    How the numbers were chosen. The paper gives only the 54 cm arm length, so
    ``a2 + a3 = 0.54`` m, split 0.28 m (upper arm) / 0.26 m (forearm) as in a human arm.
    Table 3's start (22, 2, -50) cm lies 54.7 cm from the frame origin, i.e. beyond a 54 cm
    arm pivoting there, so the pitch axis must sit below the origin of the paper's frame:
    ``d1 = -0.06`` m puts the start 49.2 cm, goal P1 (15, 38, -36) cm 50.7 cm and goal P2
    (5, 38, -36) cm 48.4 cm from the pitch axis, each at least 3.3 cm inside full extension
    (the task asks for ≥ 2 cm). Joint limits keep the hand in front of and around the body
    and allow both elbow branches (θ3 of either sign).

    ``max_joint_speed`` (rad/s) bounds the joints' speeds: one value for every joint, or one per
    joint (base to hand: servos differ); ``dt`` (s) is the control period, so one step moves joint
    ``i`` at most ``joint_speeds[i] * dt`` ([`max_step`][]).
    """

    joints: tuple[DHJoint, ...] = field(default_factory=_paper_joints)
    max_joint_speed: float | tuple[float, float, float] = np.pi / 2
    dt: float = 0.05
    name: str = "paper"
    """What the arm is called (an arm file's ``name``); part of the arm's identity, as its numbers are."""
    home_q: tuple[float, float, float] | None = None
    """The pose the arm rests in (an arm file's ``home``), rad; ``None``: hanging straight down (0, -π/2, 0)."""
    workspace: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] | None = None
    """The box sampled tasks lie in, ((x_lo, x_hi), (y_lo, y_hi), (z_lo, z_hi)) m (an arm file's
    ``[workspace]``); ``None``: derived from the reach ([`assistive_arm_gym.sim.tasks.Workspace.for_arm`][])."""
    hand_radius: float | None = None
    """The hand's sphere radius for collision checks, m (an arm file's ``hand_radius``; ``None``: [`HAND_RADIUS`][])."""
    wrist: Wrist | None = None
    """A wrist pitch joint and tool after the three joints (an arm file's ``[wrist]``); the hand is then the
    tool's tip. ``None``: no wrist, the hand is the end of joint 3's row."""

    def __post_init__(self) -> None:
        if not isinstance(self.joints, tuple) or len(self.joints) != 3:
            raise ValueError(f"ArmSpec needs exactly 3 D-H joints, got {len(self.joints)}")
        for i, j in enumerate(self.joints):
            if j.name != "":  # unnamed joints are written joint1..joint3
                check_name(j.name, f"joint {i + 1} name")
            values = (j.a, j.d, j.alpha, j.offset, *j.qlim)
            if not all(_is_number(v) and np.isfinite(v) for v in values) or len(j.qlim) != 2:
                raise ValueError(
                    f"joint {i + 1} {j.name!r}: every D-H value and both limits must be finite numbers, got {values}"
                )
            lo, hi = j.qlim
            if not lo < hi:
                raise ValueError(f"joint {i + 1} {j.name!r}: qlim [{lo:g}, {hi:g}] rad must have lower < upper")
            if lo < -LIMIT_RAD or hi > LIMIT_RAD:
                raise ValueError(f"joint {i + 1} {j.name!r}: qlim [{lo:.4g}, {hi:.4g}] rad must lie within ±2π")
            if max(abs(j.a), abs(j.d)) > MAX_LINK_M:
                raise ValueError(
                    f"joint {i + 1} {j.name!r}: a = {j.a:.4g}, d = {j.d:.4g} m; a link here is at most {MAX_LINK_M:g} m"
                )
        speed = self.max_joint_speed
        many = isinstance(speed, (tuple, list))
        speeds: tuple[Any, ...] = tuple(speed) if isinstance(speed, (tuple, list)) else (speed,)
        if len(speeds) != (3 if many else 1) or not all(_is_number(v) and v > 0 and np.isfinite(v) for v in speeds):
            raise ValueError(
                f"ArmSpec.max_joint_speed must be a positive finite number or three (one per joint), rad/s, got {speed!r:.80}"
            )
        if many:  # three equal speeds are one speed: the same arm, the same file
            object.__setattr__(self, "max_joint_speed", float(speeds[0]) if len(set(speeds)) == 1 else tuple(map(float, speeds)))
        if max(float(v) for v in speeds) > MAX_JOINT_SPEED:
            raise ValueError(f"ArmSpec.max_joint_speed is at most {MAX_JOINT_SPEED:g} rad/s, got {speed!r:.80}")
        if not (_is_number(self.dt) and DT_RANGE[0] <= self.dt <= DT_RANGE[1]):
            raise ValueError(f"ArmSpec.dt is the control period, {DT_RANGE[0]:g}..{DT_RANGE[1]:g} s, got {self.dt!r:.80}")
        check_name(self.name, "ArmSpec.name")
        names = [j.name for j in self.joints if j.name] + ([self.wrist.name] if isinstance(self.wrist, Wrist) else [])
        twice = next((n for n in names if names.count(n) > 1), None)
        if twice is not None:
            raise ValueError(f"joint names must differ (they name the URDF's joints and links); {twice!r} is given twice")
        if self.home_q is not None:
            h = self.home_q
            if len(h) != 3 or not all(_is_number(v) and np.isfinite(v) for v in h):
                raise ValueError(f"home must be 3 finite joint angles in rad, got {list(h)!r}")
            lim = self.qlim
            out = [i + 1 for i in range(3) if not lim[i, 0] <= h[i] <= lim[i, 1]]
            if out:
                raise ValueError(
                    f"home {[float(v) for v in h]} rad is outside the limits of joint {out[0]} {lim[out[0] - 1].tolist()}"
                )
        if self.workspace is not None:
            w = self.workspace
            if len(w) != 3 or not all(len(r) == 2 and all(_is_number(v) and np.isfinite(v) for v in r) for r in w):
                raise ValueError(f"workspace must be three [low, high] ranges (x, y, z) in m, got {w!r}")
            for axis, (lo, hi) in zip("xyz", w):
                if not lo < hi:
                    raise ValueError(f"workspace {axis} range [{lo:g}, {hi:g}] m must have low < high")
        for what, r in [(f"joint {i + 1} radius", j.radius) for i, j in enumerate(self.joints)] + [
            ("hand_radius", self.hand_radius)
        ]:
            if r is not None and not (_is_number(r) and 0 < r <= 0.5):
                raise ValueError(f"{what} must be a number in (0, 0.5] m, got {r!r:.80}")
        self._check_wrist()
        if self.reach_bound < 1e-3:
            raise ValueError("the D-H chain has no reach: its links' lengths (a, d of joints 2 and 3) are all zero")

    def _check_wrist(self) -> None:
        w = self.wrist
        if w is None:
            return
        if not isinstance(w, Wrist):
            raise ValueError(f"ArmSpec.wrist must be a Wrist or None, got {type(w).__name__}")
        j1, j2, j3 = self.joints
        if not (np.isclose(abs(j1.alpha), np.pi / 2) and j2.alpha == 0 and j3.alpha == 0):
            raise ValueError(
                "a wrist pitches in the plane of joints 2 and 3: it needs alpha1 = ±90° and alpha2 = alpha3 = 0, "
                f"got {[j.alpha for j in self.joints]} rad"
            )
        if self.home_q is not None:
            q4 = float(wrist_angle(np.asarray(self.home_q, dtype=np.float64), self))
            if not w.qlim[0] <= q4 <= w.qlim[1]:
                raise ValueError(f"home puts the wrist {w.name!r} at {q4:.4f} rad, outside its limits {list(w.qlim)}")

    @property
    def paper_family(self) -> bool:
        """The paper's D-H structure (a1 = 0, α1 = ±90°, α2 = α3 = 0, d2 = d3 = 0): a yaw joint, then two
        pitch joints in one plane. Its inverse kinematics is analytic; other chains are solved numerically."""
        j1, j2, j3 = self.joints
        return bool(
            j1.a == 0 and np.isclose(abs(j1.alpha), np.pi / 2) and j2.alpha == 0 and j3.alpha == 0 and j2.d == 0 and j3.d == 0
        )

    @property
    def reach_bound(self) -> float:
        """An upper bound of the hand's distance from the point (0, 0, d1), m: the lengths of the links."""
        tool = 0.0 if self.wrist is None else self.wrist.length
        return float(sum(np.hypot(j.a, j.d) for j in self.joints[1:]) + abs(self.joints[0].a) + tool)

    # Derived values are properties so they can never drift from the rows.
    @property
    def qlim(self) -> np.ndarray:
        """Joint limits as an array of shape (3, 2), rad."""
        return np.array([j.qlim for j in self.joints], dtype=np.float64)

    @property
    def joint_speeds(self) -> np.ndarray:
        """Each joint's speed limit, shape (3,), rad/s (``max_joint_speed`` for every joint, or its three values)."""
        return np.broadcast_to(np.asarray(self.max_joint_speed, dtype=np.float64), (3,)).copy()

    @property
    def max_step(self) -> np.ndarray:
        """Each joint's largest angle change in one control period, shape (3,), rad."""
        return self.joint_speeds * self.dt

    @property
    def chain_lengths(self) -> np.ndarray:
        """For each joint, the length of the chain beyond it (its rows' and the later rows' ``|(a, d)|``), (3,), m:
        a bound of any arm point's distance from that joint's axis, so of how far a turn of it moves the arm."""
        lengths = [float(np.hypot(j.a, j.d)) for j in self.joints]
        tool = 0.0 if self.wrist is None else self.wrist.length  # the tool is beyond every joint
        return np.array([sum(lengths[i:]) + tool for i in range(3)])

    @property
    def link_radii(self) -> np.ndarray:
        """Each link's capsule radius, (3,), m ([`LINK_RADIUS`][] where a joint gives none)."""
        return np.array([LINK_RADIUS if j.radius is None else j.radius for j in self.joints], dtype=np.float64)

    @property
    def hand_sphere(self) -> float:
        """The hand's sphere radius, m ([`HAND_RADIUS`][] unless ``hand_radius`` is given)."""
        return HAND_RADIUS if self.hand_radius is None else float(self.hand_radius)

    @property
    def reach(self) -> float:
        """Full extension: distance from the pitch axis to the hand with the elbow straight, m (for arms
        outside the paper's family or with a wrist: [`reach_bound`][])."""
        if not self.paper_family or self.wrist is not None:
            return self.reach_bound
        return float(sum(abs(j.a) for j in self.joints[1:]))

    @property
    def min_reach(self) -> float:
        """Closest the hand can come to the pitch axis within the elbow's limits, m (0 outside the paper's family
        or with a wrist)."""
        if not self.paper_family or self.wrist is not None:
            return 0.0
        a2, a3 = abs(self.joints[1].a), abs(self.joints[2].a)
        lo, hi = self.joints[2].qlim
        # |hand - shoulder|^2 = a2^2 + a3^2 + 2 a2 a3 cos(theta3): smallest at the smallest cosine.
        folds_fully = any(lo <= k * np.pi <= hi for k in (-1, 1))
        cmin = -1.0 if folds_fully else min(np.cos(lo), np.cos(hi))
        return float(np.sqrt(max(a2 * a2 + a3 * a3 + 2 * a2 * a3 * cmin, 0.0)))

    @property
    def shoulder(self) -> np.ndarray:
        """Position of the pitch axis (centre of the reachable sphere), m."""
        return np.array([0.0, 0.0, self.joints[0].d])

    @property
    def home(self) -> np.ndarray:
        """Named pose: the arm's rest pose (``home_q``; default hanging straight down), rad."""
        return np.array([0.0, -np.pi / 2, 0.0]) if self.home_q is None else np.array(self.home_q, dtype=np.float64)

    @property
    def zero(self) -> np.ndarray:
        """Named pose: all joint angles zero (arm straight out along x), rad."""
        return np.zeros(3)

    def to_dict(self) -> dict:
        d = asdict(self)
        # Radii left at their defaults are not written: the arm's dict (and file) stays as before they existed.
        d["joints"] = [
            {k: v for k, v in dict(j, qlim=list(j["qlim"])).items() if not (k == "radius" and v is None)} for j in d["joints"]
        ]
        if self.hand_radius is None:
            del d["hand_radius"]
        d["home_q"] = None if self.home_q is None else list(self.home_q)
        d["workspace"] = None if self.workspace is None else [list(r) for r in self.workspace]
        if self.wrist is None:  # an arm without a wrist: its dict (and file) stays as before wrists existed
            del d["wrist"]
        else:
            d["wrist"] = {k: v for k, v in dict(d["wrist"], qlim=list(self.wrist.qlim)).items() if v is not None}
        return d

    @classmethod
    def from_dict(cls, d: dict) -> ArmSpec:
        """The spec of `to_dict` (a run's or a controller file's; files written before arms had a
        name, a home or a workspace are the paper's arm)."""
        joints = tuple(DHJoint(**{**j, "qlim": tuple(j["qlim"])}) for j in d["joints"])
        home, ws = d.get("home_q"), d.get("workspace")
        return cls(
            joints=joints,
            max_joint_speed=_speed(d["max_joint_speed"]),
            dt=float(d["dt"]),
            name=str(d.get("name", "paper")),
            home_q=None if home is None else (float(home[0]), float(home[1]), float(home[2])),
            workspace=None if ws is None else tuple((float(lo), float(hi)) for lo, hi in ws),  # type: ignore[arg-type]
            hand_radius=None if d.get("hand_radius") is None else float(d["hand_radius"]),
            wrist=None if d.get("wrist") is None else Wrist(**{**d["wrist"], "qlim": tuple(d["wrist"]["qlim"])}),
        )

    @classmethod
    def from_file(cls, path: str | Path) -> ArmSpec:
        """The arm of a TOML arm file ([`assistive_arm_gym.sim.armfile`][]); ``ValueError`` naming the file and what is wrong."""
        return cls._checked(read_arm_file(path), path)

    def to_file(self, path: str | Path) -> Path:
        """Write the arm as a TOML arm file that [`from_file`][] reads back to this spec."""
        return write_arm_file(self.to_dict(), path)

    @classmethod
    def from_urdf(cls, path: str | Path, name: str | None = None) -> ArmSpec:
        """The arm of a URDF whose chain is three revolute joints that map to D-H rows, and a wrist's fourth
        where its ``<assistive_arm_gym>`` element says so ([`read_urdf`][])."""
        return cls._checked(read_urdf(path, name), path)

    @classmethod
    def _checked(cls, d: dict, path: str | Path) -> ArmSpec:
        try:
            return cls.from_dict(d)
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None

    def to_urdf(self, name: str | None = None, radius: float = 0.02) -> str:
        """The arm as URDF (the robot format ROS 2 / MoveIt, MuJoCo, PyBullet and viser read).

        Links ``base_link`` -> (revolute ``<joint>``, about z) -> ``<joint>_link`` -> (fixed
        ``<joint>_dh``: the row's offset, d, a and alpha) -> ``<joint>_frame`` ... -> ``hand``:
        each D-H row ``Rz(θ + offset) Tz(d) Tx(a) Rx(α)`` as a revolute joint followed by a fixed
        one, so the URDF's joint values are this package's ``q`` and its ``hand`` frame sits at
        [`forward_kinematics`][]. A wrist is a fourth revolute joint (its angle [`wrist_angle`][])
        and its tool's row, ending at ``hand``. Joint limits are ``qlim``, velocities ``joint_speeds``. Each
        link is drawn as a cylinder of ``radius`` along its D-H segment. The robot is called ``name``
        (default: the arm's); an ``<assistive_arm_gym>`` element keeps what URDF has no place for (the
        control period, home and workspace), so [`from_urdf`][] gives this spec back.
        """
        return write_urdf(self.to_dict(), name or self.name, radius)


def _speed(v) -> float | tuple[float, float, float]:
    """``max_joint_speed`` as a spec's dict holds it (a number, or a list of three) as the field takes it."""
    return tuple(float(x) for x in v) if isinstance(v, (list, tuple)) else float(v)  # type: ignore[return-value]


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)


def _as_q(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (3,):
        raise ValueError(f"joint angles must have shape (..., 3), got {q.shape}")
    return q


def forward_kinematics(q: np.ndarray, spec: ArmSpec | None = None) -> np.ndarray:
    """Hand position ``[..., 3]`` (m) for joint angles ``q[..., 3]`` (rad).

    Applies the spec's D-H rows from the hand back to the base to the origin of the last
    frame, which is the product ``A1 A2 A3 (0, 0, 0, 1)`` without forming matrices.
    """
    spec = spec or ArmSpec()
    q = _as_q(q)
    return np.moveaxis(hand_components(np.moveaxis(q, -1, 0), spec), 0, -1)


def _clean(v: float) -> float:
    # cos(pi/2) is 6e-17, not 0: snap so that structural zeros cost no arithmetic.
    return 0.0 if abs(v) < 1e-12 else (1.0 if abs(v - 1) < 1e-12 else (-1.0 if abs(v + 1) < 1e-12 else v))


def _mul(k, v):
    if (isinstance(k, float) and k == 0.0) or (isinstance(v, float) and v == 0.0):
        return 0.0
    if isinstance(k, float) and k == 1.0:
        return v
    if isinstance(k, float) and k == -1.0:
        return -v
    return k * v


def _add(u, v):
    if isinstance(u, float) and u == 0.0:
        return v
    if isinstance(v, float) and v == 0.0:
        return u
    return u + v


def hand_components(q: np.ndarray, spec: ArmSpec) -> np.ndarray:
    """[`forward_kinematics`][] on component-major joint angles ``q[3, ...]``; returns ``hand[3, ...]``.

    The simulation core keeps its lanes component-major and calls this directly. Terms that
    the spec makes structurally zero (a = 0, d = 0, alpha = 0 or ±90°) are skipped.
    """
    offsets = [j.offset for j in spec.joints]
    th = q + np.array(offsets, dtype=q.dtype).reshape((3,) + (1,) * (q.ndim - 1)) if any(offsets) else q
    cos, sin = np.cos(th), np.sin(th)
    x = y = z = 0.0  # the point, expressed in the frame of the joint being applied
    for i in (2, 1, 0):
        j = spec.joints[i]
        c, s = cos[i], sin[i]
        ca, sa = _clean(float(np.cos(j.alpha))), _clean(float(np.sin(j.alpha)))
        # A = Rz(theta) Tz(d) Tx(a) Rx(alpha) applied to (x, y, z).
        px = _add(x, float(j.a))
        py = _add(_mul(ca, y), _mul(-sa, z))
        pz = _add(_mul(sa, y), _mul(ca, z))
        x = _add(_mul(c, px), _mul(-1.0, _mul(s, py)))
        y = _add(_mul(s, px), _mul(c, py))
        z = _add(pz, float(j.d))
    if spec.wrist is not None:  # the hand is the tool's tip: the wrist centre plus the tool
        tool = _tool_components(th, cos, sin, spec)
        x, y, z = _add(x, tool[0]), _add(y, tool[1]), _add(z, tool[2])
    out = np.empty(q.shape, dtype=q.dtype)
    out[0], out[1], out[2] = x, y, z
    return out


def _tool_components(th: np.ndarray, cos: np.ndarray, sin: np.ndarray, spec: ArmSpec) -> tuple:
    """The tool's vector from the wrist centre to its tip in the base frame, three components, for the
    angles ``th`` (3, ...) with offsets and their cosines and sines: ``L (cos φ x1 + sin φ y1)`` with
    frame 1's axes ``x1``, ``y1`` and the tool's angle ``φ`` in their plane ([`Wrist`][])."""
    w = spec.wrist
    assert w is not None
    alpha1 = spec.joints[0].alpha
    ca, sa = _clean(float(np.cos(alpha1))), _clean(float(np.sin(alpha1)))
    if w.level:  # a constant angle in frame 1's plane: the same elevation in every pose
        phi = float(np.sign(sa)) * w.pitch
        cp, sp = w.length * _clean(float(np.cos(phi))), w.length * _clean(float(np.sin(phi)))
    else:
        phi = th[1] + th[2] + (w.pitch + w.offset)
        cp, sp = w.length * np.cos(phi), w.length * np.sin(phi)
    c1, s1 = cos[0], sin[0]
    # x1 = Rz(θ1) e_x = (c1, s1, 0); y1 = Rz(θ1) Rx(α1) e_y = (-s1 cα, c1 cα, sα)
    tx = _add(_mul(cp, c1), _mul(-1.0, _mul(sp, _mul(ca, s1))))
    ty = _add(_mul(cp, s1), _mul(sp, _mul(ca, c1)))
    return tx, ty, _mul(sp, sa)


def wrist_angle(q: np.ndarray, spec: ArmSpec) -> np.ndarray:
    """The wrist's joint angle ``q4[...]`` (rad, before its offset) that the [`Wrist`][]'s rule sets for
    joint angles ``q[..., 3]``: with ``level``, ``sgn(α1)·pitch - (q2 + o2 + q3 + o3) - o4`` (the tool keeps
    its elevation, wrapped to [-π, π)); without, ``pitch``. ``ValueError`` for an arm without a wrist."""
    w = spec.wrist
    if w is None:
        raise ValueError(f"arm {spec.name!r} has no wrist")
    q = _as_q(q)
    if not w.level:
        return np.full(q.shape[:-1], float(w.pitch))
    j1, j2, j3 = spec.joints
    sign = float(np.sign(_clean(float(np.sin(j1.alpha)))))
    q4 = sign * w.pitch - (q[..., 1] + j2.offset + q[..., 2] + j3.offset) - w.offset
    return (q4 + np.pi) % (2 * np.pi) - np.pi  # a turn more or less is the same pose: the servo's angle in [-π, π)


def jacobian_components(q: np.ndarray, spec: ArmSpec, hand: np.ndarray | None = None) -> np.ndarray:
    """The hand's position Jacobian ``J[r, c, ...] = d hand_r / d q_c`` for component-major ``q[3, ...]``.

    Every joint is revolute about the z axis of the frame before it (standard D-H), so column
    i is ``z_{i-1} x (hand - o_{i-1})`` with the frames' origins ``o`` and axes ``z`` built up
    the chain; structurally zero terms are skipped as in [`hand_components`][]. ``hand``
    (3, ...) may be passed if already known. A level wrist turns back what joints 2 and 3 turn, so
    the tool only moves with the base: their columns take the wrist centre instead of the hand.
    """
    offsets = np.array([j.offset for j in spec.joints], dtype=q.dtype).reshape((3,) + (1,) * (q.ndim - 1))
    th = q + offsets if np.any(offsets) else q
    cos, sin = np.cos(th), np.sin(th)
    if hand is None:
        hand = hand_components(q, spec)
    centre: Any = hand  # the point joints 2 and 3 move rigidly
    if spec.wrist is not None and spec.wrist.level:
        tool = _tool_components(th, cos, sin, spec)
        centre = [_add(hand[k], _mul(-1.0, tool[k])) for k in range(3)]
    # Rotation R (rows of columns) and origin o of frame i in the base frame, starting at the base.
    R: list[list] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    o: list = [0.0, 0.0, 0.0]
    jac = np.empty((3, 3) + q.shape[1:], dtype=q.dtype)
    for i, j in enumerate(spec.joints):
        z = [R[0][2], R[1][2], R[2][2]]
        p = hand if i == 0 else centre
        r = [_add(p[k], _mul(-1.0, o[k])) for k in range(3)]
        col = (
            _add(_mul(z[1], r[2]), _mul(-1.0, _mul(z[2], r[1]))),
            _add(_mul(z[2], r[0]), _mul(-1.0, _mul(z[0], r[2]))),
            _add(_mul(z[0], r[1]), _mul(-1.0, _mul(z[1], r[0]))),
        )
        for k in range(3):
            jac[k, i] = col[k]
        c, s = cos[i], sin[i]
        ca, sa = _clean(float(np.cos(j.alpha))), _clean(float(np.sin(j.alpha)))
        # A = Rz(theta) Tz(d) Tx(a) Rx(alpha): rotation rows and translation (a c, a s, d).
        rot = [[c, _mul(-1.0, _mul(ca, s)), _mul(sa, s)], [s, _mul(ca, c), _mul(-1.0, _mul(sa, c))], [0.0, sa, ca]]
        t = [_mul(float(j.a), c), _mul(float(j.a), s), float(j.d)]
        o = [_add(o[k], _add(_add(_mul(R[k][0], t[0]), _mul(R[k][1], t[1])), _mul(R[k][2], t[2]))) for k in range(3)]
        R = [
            [_add(_add(_mul(R[k][0], rot[0][m]), _mul(R[k][1], rot[1][m])), _mul(R[k][2], rot[2][m])) for m in range(3)]
            for k in range(3)
        ]
    return jac


def jacobian(q: np.ndarray, spec: ArmSpec | None = None) -> np.ndarray:
    """The hand's position Jacobian ``[..., 3, 3]`` (m/rad) for joint angles ``q[..., 3]``:
    ``J[..., r, c] = d hand_r / d q_c``."""
    spec = spec or ArmSpec()
    q = _as_q(q)
    jac = jacobian_components(np.moveaxis(q, -1, 0), spec)
    return np.moveaxis(np.moveaxis(jac, 0, -1), 0, -1)


def joint_frames(q: np.ndarray, spec: ArmSpec | None = None) -> np.ndarray:
    """The chain of homogeneous transforms ``T_0^i`` for i = 1..3 (1..4 with a wrist), shape ``[..., 3, 4, 4]``
    (``[..., 4, 4, 4]``).

    ``T[..., i, :3, 3]`` is the origin of frame i+1 in the base frame; the last is the hand (with a
    wrist: the third is the wrist centre, the fourth the tool's tip at [`wrist_angle`][]).
    Used for drawing the arm; [`forward_kinematics`][] is the fast path for the hand alone.
    """
    spec = spec or ArmSpec()
    q = _as_q(q)
    rows = [(q[..., i] + j.offset, j.a, j.d, j.alpha) for i, j in enumerate(spec.joints)]
    if spec.wrist is not None:
        rows.append((wrist_angle(q, spec) + spec.wrist.offset, spec.wrist.length, 0.0, 0.0))
    out = np.empty(q.shape[:-1] + (len(rows), 4, 4))
    T = np.broadcast_to(np.eye(4), q.shape[:-1] + (4, 4))
    for i, (th, a, d, alpha) in enumerate(rows):
        c, s = np.cos(th), np.sin(th)
        ca, sa = np.cos(alpha), np.sin(alpha)
        A = np.zeros(q.shape[:-1] + (4, 4))
        A[..., 0, 0], A[..., 0, 1], A[..., 0, 2], A[..., 0, 3] = c, -s * ca, s * sa, a * c
        A[..., 1, 0], A[..., 1, 1], A[..., 1, 2], A[..., 1, 3] = s, c * ca, -c * sa, a * s
        A[..., 2, 1], A[..., 2, 2], A[..., 2, 3] = sa, ca, d
        A[..., 3, 3] = 1.0
        T = T @ A
        out[..., i, :, :] = T
    return out
