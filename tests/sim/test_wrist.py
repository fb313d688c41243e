"""A wrist with ``level = true``: the tool keeps its pitch along every step, FK(IK(p)) = p, the wrist's limits
are checked step by step, the URDF carries it, the SO-101 and OpenManipulator-X files are their URDFs' arms,
and arms without a wrist are as before."""

from __future__ import annotations

import dataclasses
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from assistive_arm_gym.envs.reach_env import AssistiveArmReachEnv
from assistive_arm_gym.sim.arm import ArmSpec, DHJoint, Wrist, forward_kinematics, jacobian, joint_frames, wrist_angle
from assistive_arm_gym.sim.ik import inverse_kinematics, numerical_ik, tracking_ik
from assistive_arm_gym.sim.scene import arm_segments, segment_names
from assistive_arm_gym.sim.step import ReachConfig
from assistive_arm_gym.sim.tasks import Workspace, sample_tasks
from assistive_arm_gym.sim.wrist import WristLimitError, check_wrist, wrist_angles

ARMS = Path(__file__).parents[2] / "examples" / "arms"
WRIST_ARMS = ["so101", "open_manipulator_x"]


def _dh(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1.0]])


def _chain(path: Path, q: np.ndarray, q4: float) -> np.ndarray:
    """The tool's tip frame, composed from the arm file's numbers (read here, not by ArmSpec): the three
    D-H rows, then the wrist's row Rz(q4 + offset) Tx(length)."""
    data = tomllib.loads(path.read_text())
    T = np.eye(4)
    for qi, j in zip(q, data["joints"]):
        T = T @ _dh(qi + j.get("offset", 0.0), j["d"], j["a"], j["alpha"])
    w = data["wrist"]
    return T @ _dh(q4 + w.get("offset", 0.0), 0.0, w["length"], 0.0)


def _tool_pitch(T: np.ndarray) -> float:
    """The tool's elevation above the horizontal (deg): its frame's x axis is along the tool."""
    x = T[:3, 0]
    return float(np.degrees(np.arctan2(x[2], np.hypot(x[0], x[1]))))


def _rollout(spec: ArmSpec, mode: str, start_q, goal, steps: int = 120) -> tuple[np.ndarray, bool]:
    env = AssistiveArmReachEnv(ReachConfig(spec=spec, action_mode=mode))
    _, info = env.reset(seed=0, options={"start_q": start_q, "goal": goal})
    qs, goal = [info["q"]], np.asarray(goal)
    q_goal = inverse_kinematics(goal, spec).q
    for _ in range(steps):
        if mode == "joint":
            a = np.clip((q_goal - info["q"]) / spec.max_step, -1, 1)
        else:
            a = np.clip((goal - info["hand"]) * 20.0, -1, 1)
        _, _, term, trunc, info = env.step(a.astype(np.float32))
        qs.append(info["q"])
        if term or trunc:
            break
    return np.array(qs), bool(info["is_success"])


@pytest.mark.parametrize("mode", ["joint", "hand_velocity"])
def test_the_tool_keeps_its_pitch_over_every_step_of_a_motion_on_the_so101(mode):
    path = ARMS / "so101.toml"
    spec = ArmSpec.from_file(path)
    reached = 0
    for task in sample_tasks(np.random.default_rng(3), 8, spec):
        qs, ok = _rollout(spec, mode, task.start_q, task.goal)
        reached += ok
        q4 = check_wrist(qs, spec)  # the angles deploy would command the wrist's servo; inside its limits
        frames = [_chain(path, q, w) for q, w in zip(qs, q4)]
        pitch = np.array([_tool_pitch(T) for T in frames])
        assert np.abs(pitch - pitch[0]).max() < 0.5  # the target: within 0.5° of its start at every step
        assert np.abs(pitch).max() < 1e-6  # and it is the file's pitch, 0: level
        tips = np.array([T[:3, 3] for T in frames])
        np.testing.assert_allclose(tips, forward_kinematics(qs, spec), atol=1e-12)  # the hand is the tool's tip
    assert reached >= 7


@pytest.mark.parametrize("name", WRIST_ARMS)
def test_ik_then_fk_is_the_goal_across_the_workspace(name):
    spec = ArmSpec.from_file(ARMS / f"{name}.toml")
    ws = Workspace.for_arm(spec)
    rng = np.random.default_rng(0)
    lo, hi = np.array([r[0] for r in spec.workspace]), np.array([r[1] for r in spec.workspace])
    goals = rng.uniform(lo, hi, size=(2000, 3))
    ik = inverse_kinematics(goals, spec)
    assert ik.success.mean() > 0.95
    np.testing.assert_allclose(forward_kinematics(ik.q[ik.success], spec), goals[ik.success], atol=1e-9)
    assert check_wrist(ik.q[ik.success], spec, motion=False).shape == (ik.success.sum(),)  # every solution's wrist within limits
    assert set(ik.reason[~ik.success]) <= {"wrist limits", "joint limits"}
    # the numerical solver and the tracking IK agree with the closed form
    num = numerical_ik(goals[:100], spec)
    both = num.success & ik.success[:100]
    np.testing.assert_allclose(forward_kinematics(num.q[both], spec), goals[:100][both], atol=1e-6)
    q_near = ik.q[ik.success][:200] + 0.01
    tracked, ok = tracking_ik(goals[ik.success][:200].T, q_near.T, spec)
    np.testing.assert_allclose(tracked.T[ok], ik.q[ik.success][:200][ok], atol=1e-9)
    assert ok.mean() > 0.95
    assert ws.contains(goals[ik.success][:50], spec).all()


@pytest.mark.parametrize("level", [True, False])
@pytest.mark.parametrize("name", WRIST_ARMS)
def test_the_jacobian_is_the_tips_derivative(name, level):
    spec = ArmSpec.from_file(ARMS / f"{name}.toml")
    assert spec.wrist is not None
    spec = dataclasses.replace(spec, wrist=dataclasses.replace(spec.wrist, level=level, pitch=0.0 if level else 0.3))
    q = np.random.default_rng(1).uniform(spec.qlim[:, 0], spec.qlim[:, 1], size=(100, 3))
    e = 1e-6
    fd = np.stack([(forward_kinematics(q + e * d, spec) - forward_kinematics(q - e * d, spec)) / (2 * e) for d in np.eye(3)], -1)
    np.testing.assert_allclose(jacobian(q, spec), fd, atol=1e-8)
    hand = forward_kinematics(q, spec)
    ik = inverse_kinematics(hand, spec)
    np.testing.assert_allclose(forward_kinematics(ik.q[ik.success], spec), hand[ik.success], atol=1e-6)


def test_the_wrist_function_names_the_step_that_leaves_its_limits_or_speed():
    spec = ArmSpec.from_file(ARMS / "so101.toml")
    w = spec.wrist
    assert w is not None and w.max_speed is not None
    # q2 + q3 swept so that the level rule asks the wrist for more and more: it leaves its limit at one step
    sweep = np.linspace(0.0, 2.0, 41)
    qs = np.stack([np.zeros_like(sweep), sweep / 2, sweep / 2], axis=1)
    q4 = wrist_angle(qs, spec)
    first = int(np.flatnonzero(q4 < w.qlim[0])[0])
    out = wrist_angles(qs, spec)
    assert not out.ok and out.first_bad == first and out.within[:first].all() and not out.within[first]
    assert (
        out.problem is not None and f"step {first}:" in out.problem and "'wrist_flex'" in out.problem and "limits" in out.problem
    )
    with pytest.raises(WristLimitError, match=rf"arm 'so101': step {first}: the wrist 'wrist_flex' would be at -1\.\d+ rad"):
        check_wrist(qs, spec)
    # inside its limits but too fast between two poses dt apart
    jump = np.array([[0.0, 0.0, 0.0], [0.0, 0.2, 0.2]])  # the wrist turns 0.4 rad in 0.05 s: 8 rad/s
    fast = wrist_angles(jump, spec)
    assert fast.first_bad == 1 and "max_speed 4.7 rad/s" in str(fast.problem)
    assert wrist_angles(jump[:1], spec).ok  # one pose: only the limits
    np.testing.assert_allclose(check_wrist(qs[:first], spec), q4[:first])
    # the IK refuses a goal whose only solutions put the wrist outside its limits
    low = forward_kinematics(np.array([0.0, 1.2, 1.6]), dataclasses.replace(spec, wrist=dataclasses.replace(w, qlim=(-4.0, 4.0))))
    ik = inverse_kinematics(low, spec)
    assert not ik.success and ik.reason == "wrist limits"
    with pytest.raises(ValueError, match="has no wrist"):
        wrist_angles(np.zeros(3), ArmSpec())


@pytest.mark.parametrize("path", sorted(p for p in ARMS.glob("*.toml") if "calibration" not in p.name), ids=lambda p: p.stem)
def test_arms_without_a_wrist_are_as_before(path, tmp_path):
    spec = ArmSpec.from_file(path)
    again = spec.to_file(tmp_path / "again.toml")
    assert ArmSpec.from_file(again) == spec
    if spec.wrist is not None:
        assert "[wrist]" in again.read_text()
        return
    text = again.read_text()
    assert "wrist" not in text and "wrist" not in spec.to_dict() and "wrist" not in spec.to_urdf()
    assert len(joint_frames(spec.home, spec)) == 3
    assert segment_names(spec)[-1] == "hand" and not any("tool" in n for n in segment_names(spec))


def test_the_default_arm_is_the_papers_as_before():
    spec = ArmSpec()
    assert spec == ArmSpec.from_file(ARMS / "paper.toml") and spec.wrist is None
    assert set(spec.to_dict()) == {"joints", "max_joint_speed", "dt", "name", "home_q", "workspace"}
    # eq. 1 of the paper, written out
    q = np.array([0.3, -0.7, 1.1])
    r = 0.28 * np.cos(q[1]) + 0.26 * np.cos(q[1] + q[2])
    want = [np.cos(q[0]) * r, np.sin(q[0]) * r, -0.06 + 0.28 * np.sin(q[1]) + 0.26 * np.sin(q[1] + q[2])]
    np.testing.assert_allclose(forward_kinematics(q, spec), want, atol=1e-15)
    assert spec.reach == pytest.approx(0.54) and spec.min_reach > 0


def _urdf_tip(root: ET.Element, cfg: dict[str, float]) -> np.ndarray:
    """The ``hand`` link's position, composing the URDF's joints (origin rpy/xyz, then a turn about z)."""

    def rpy(r: float, p: float, y: float) -> np.ndarray:  # URDF: Rz(y) Ry(p) Rx(r)
        Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
        Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
        return _dh(y, 0, 0, 0)[:3, :3] @ Ry @ Rx

    by_child = {j.find("child").get("link"): j for j in root.findall("joint")}  # type: ignore[union-attr]
    chain, link = [], "hand"
    while link in by_child:
        j = by_child[link]
        chain.append(j)
        link = j.find("parent").get("link")  # type: ignore[union-attr]
    T = np.eye(4)
    for j in reversed(chain):
        o = j.find("origin")
        A = np.eye(4)
        A[:3, :3] = rpy(*map(float, o.get("rpy").split()))  # type: ignore[union-attr]
        A[:3, 3] = list(map(float, o.get("xyz").split()))  # type: ignore[union-attr]
        T = T @ A @ (_dh(cfg[j.get("name")], 0, 0, 0) if j.get("type") == "revolute" else np.eye(4))
    return T[:3, 3]


@pytest.mark.parametrize("name", WRIST_ARMS)
def test_the_urdf_has_the_wrist_and_reads_back_to_the_spec(name, tmp_path):
    spec = ArmSpec.from_file(ARMS / f"{name}.toml")
    assert spec.wrist is not None
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(spec.to_urdf())
    root = ET.parse(urdf).getroot()
    revolute = [j for j in root.findall("joint") if j.get("type") == "revolute"]
    assert [j.get("name") for j in revolute] == [*(j.name for j in spec.joints), spec.wrist.name]
    lim = revolute[-1].find("limit")
    assert lim is not None and (float(lim.get("lower", "")), float(lim.get("upper", ""))) == spec.wrist.qlim
    assert float(lim.get("velocity", "")) == spec.wrist.max_speed
    assert root.find(f"link[@name='{spec.wrist.name}_link']") is not None and root.find("link[@name='hand']") is not None
    assert ArmSpec.from_urdf(urdf) == spec
    for q in np.random.default_rng(2).uniform(spec.qlim[:, 0], spec.qlim[:, 1], size=(30, 3)):
        cfg = {j.name: v for j, v in zip(spec.joints, q)} | {spec.wrist.name: float(wrist_angle(q, spec))}
        np.testing.assert_allclose(_urdf_tip(root, cfg), forward_kinematics(q, spec), atol=1e-12)
    # a fourth revolute joint without the wrist's rule is refused, saying how to give one
    bare = tmp_path / "bare.urdf"
    bare.write_text(spec.to_urdf().replace(' wrist_level="true"', ""))
    with pytest.raises(ValueError, match=r"4 revolute joints; an arm here has 3 \(a 4th is a wrist where"):
        ArmSpec.from_urdf(bare)


# The public URDFs' joint origins (xyz of shoulder_lift, elbow_flex, wrist_flex, gripperframe; of joint2,
# joint3, joint4, end_effector_link), in the arm file's base frame at the URDFs' zero pose: the arm files'
# D-H rows must reproduce them (the files' comments say how the numbers were derived).
URDF_ZERO_POINTS = {
    # TheRobotStudio/SO-ARM100 Simulation/SO101/so101_new_calib.urdf; forward, up (the side offset dropped)
    "so101": [(0.03040, 0.14908), (0.05840, 0.26165), (0.19330, 0.26685), (0.35253, 0.25895)],
    # ROBOTIS-GIT/open_manipulator open_manipulator_x.urdf, plus the 17 mm base plate of ROBOTIS's description
    "open_manipulator_x": [(0.0, 0.0765), (0.024, 0.2045), (0.148, 0.2045), (0.274, 0.2045)],
}


@pytest.mark.parametrize("name", WRIST_ARMS)
def test_the_arm_files_are_their_urdfs_arms_and_reach_their_workspace(name):
    spec = ArmSpec.from_file(ARMS / f"{name}.toml")
    assert spec.wrist is not None and spec.wrist.level and spec.wrist.pitch == 0.0
    zero = np.zeros(3)  # the URDFs' zero pose: their wrist at 0, so here a wrist row at angle 0 (not the rule's)
    free = dataclasses.replace(spec, wrist=dataclasses.replace(spec.wrist, level=False, pitch=0.0))
    pts = joint_frames(zero, free)[:, :3, 3]
    np.testing.assert_allclose(pts[:, [0, 2]], URDF_ZERO_POINTS[name], atol=5e-4)
    assert np.all(spec.joint_speeds[1] + spec.joint_speeds[2] <= spec.wrist.max_speed)  # the wrist keeps up
    assert spec.name == name and spec.home_q is not None and spec.workspace is not None
    check_wrist(spec.home, spec)  # one pose
    tasks = sample_tasks(np.random.default_rng(5), 10, spec)
    goals = np.array([t.goal for t in tasks])
    assert inverse_kinematics(goals, spec).success.all()
    reached = sum(_rollout(spec, "hand_velocity", t.start_q, t.goal)[1] for t in tasks[:4])
    assert reached == 4
    starts = np.array([t.start_q for t in tasks])
    check_wrist(starts, spec, motion=False)  # separate poses: their limits only
    # the tool is a capsule of the collision checks
    assert segment_names(spec)[-2] == f"{spec.wrist.name} tool"
    starts_, ends, _ = arm_segments(starts.T, spec)
    np.testing.assert_allclose(ends[-2].T, forward_kinematics(starts, spec), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(ends[-2] - starts_[-2], axis=0), spec.wrist.length)


def test_bad_wrists_are_refused_with_one_line(tmp_path):
    base = (ARMS / "so101.toml").read_text()
    cases = {  # a line of the file's [wrist] table (not of its comments), changed
        "\nlevel = true\n": ("\nlevel = 1\n", r"\[wrist\] level must be true or false"),
        "\nmax_speed = 4.7\n": (
            "\nmax_speed = 4.7\nspeed = 1.0\n",
            r"\[wrist\]: unknown key 'speed' \(did you mean 'max_speed'\?\)",
        ),
        "\nqlim = [-1.65806, 1.65806]\n": ("\nqlim = [1.0, -1.0]\n", r"\[wrist\]: qlim \[1, -1\] rad must have lower < upper"),
        "\nlength = 0.1594\n": ("\nlength = -0.1\n", r"wrist: length must be in \(0, 2\] m"),
        "\nhome = [0.0, -1.0, 1.0]\n": (
            "\nhome = [0.0, -1.7, -1.6]\n",
            r"home puts the wrist 'wrist_flex' at .* outside its limits",
        ),
        "\npitch = 0.0\n": ("\n", r"\[wrist\]: missing 'pitch'"),
    }
    for old, (new, message) in cases.items():
        assert base.count(old) == 1
        bad = tmp_path / "bad.toml"
        bad.write_text(base.replace(old, new))
        with pytest.raises(ValueError, match=message):
            ArmSpec.from_file(bad)
    # a wrist pitches in the plane of joints 2 and 3
    skew = (DHJoint(a=0.0, d=0.1, alpha=np.pi / 2), DHJoint(a=0.1, d=0.0, alpha=np.pi / 2), DHJoint(a=0.1, d=0.0, alpha=0.0))
    with pytest.raises(ValueError, match=r"a wrist pitches in the plane of joints 2 and 3"):
        ArmSpec(joints=skew, wrist=Wrist(length=0.1))
