"""The arm model: D-H spec, forward kinematics against literal matrices and the D-H product, IK."""

from __future__ import annotations

import json

import numpy as np
import pytest

from assistive_arm_gym import ArmSpec, DHJoint, forward_kinematics, inverse_kinematics, joint_frames
from assistive_arm_gym.sim.tasks import PAPER_TASKS_CM, paper_task

# --- the D-H product, built here from the rows, independent of arm.py -----------------------


def _rz(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _rx(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _tz(d):
    m = np.eye(4)
    m[2, 3] = d
    return m


def _tx(a):
    m = np.eye(4)
    m[0, 3] = a
    return m


def dh_chain(q, spec: ArmSpec) -> list[np.ndarray]:
    """``[T_0^1, T_0^2, T_0^3]`` with ``A_i = Rz(θ_i + offset_i) Tz(d_i) Tx(a_i) Rx(α_i)``."""
    T = np.eye(4)
    out = []
    for qi, j in zip(q, spec.joints):
        T = T @ _rz(qi + j.offset) @ _tz(j.d) @ _tx(j.a) @ _rx(j.alpha)
        out.append(T)
    return out


GENERAL_SPEC = ArmSpec(
    joints=(
        DHJoint(a=0.05, d=0.10, alpha=0.3, offset=0.2, name="j1"),
        DHJoint(a=0.20, d=-0.07, alpha=-0.8, offset=-0.4, name="j2"),
        DHJoint(a=0.15, d=0.03, alpha=1.1, offset=0.7, name="j3"),
    )
)
"""Not the paper's arm: every a, d, alpha and offset nonzero, so no term of the FK can hide."""


# --- literal matrices, worked out by hand from Table 1 (a2 = 0.28, a3 = 0.26, d1 = -0.06) ---

# q = 0: A1 = Tz(-0.06) Rx(90°), A2 = Tx(0.28), A3 = Tx(0.26); the arm points along x.
T_ZERO = np.array(
    [
        [1.0, 0.0, 0.0, 0.54],
        [0.0, 0.0, -1.0, 0.0],
        [0.0, 1.0, 0.0, -0.06],
        [0.0, 0.0, 0.0, 1.0],
    ]
)
# q = home = (0, -90°, 0): the arm hangs straight down, hand at z = d1 - 0.54 = -0.60.
T_HOME = np.array(
    [
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, -1.0, 0.0],
        [-1.0, 0.0, 0.0, -0.60],
        [0.0, 0.0, 0.0, 1.0],
    ]
)
# q = (90°, 0, 90°): upper arm along +y, forearm straight up: hand (0, 0.28, -0.06 + 0.26).
T_SIDE_UP = np.array(
    [
        [0.0, 0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0, 0.28],
        [1.0, 0.0, 0.0, 0.20],
        [0.0, 0.0, 0.0, 1.0],
    ]
)


@pytest.mark.parametrize(
    "q, expected",
    [
        (np.zeros(3), T_ZERO),
        (ArmSpec().home, T_HOME),
        (np.array([np.pi / 2, 0.0, np.pi / 2]), T_SIDE_UP),
    ],
    ids=["zero", "home", "side_up"],
)
def test_fk_literal_matrices(q, expected):
    spec = ArmSpec()
    np.testing.assert_allclose(joint_frames(q, spec)[-1], expected, atol=1e-12)
    np.testing.assert_allclose(forward_kinematics(q, spec), expected[:3, 3], atol=1e-12)


def test_named_poses(spec):
    np.testing.assert_array_equal(spec.zero, np.zeros(3))
    np.testing.assert_allclose(forward_kinematics(spec.home, spec), [0.0, 0.0, spec.shoulder[2] - spec.reach], atol=1e-12)
    # home is inside the joint limits, so the env can start there
    assert np.all((spec.home >= spec.qlim[:, 0]) & (spec.home <= spec.qlim[:, 1]))


@pytest.mark.parametrize("arm", [ArmSpec(), GENERAL_SPEC], ids=["paper", "general"])
def test_fk_equals_dh_product(arm):
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, size=(200, 3))  # beyond the limits too: FK is pure geometry
    hand = forward_kinematics(q, arm)
    frames = joint_frames(q, arm)
    for i in range(len(q)):
        chain = dh_chain(q[i], arm)
        np.testing.assert_allclose(hand[i], chain[-1][:3, 3], atol=1e-12)
        for k in range(3):
            np.testing.assert_allclose(frames[i, k], chain[k], atol=1e-12)


def test_fk_equals_paper_eq1(spec):
    rng = np.random.default_rng(1)
    q = rng.uniform(spec.qlim[:, 0], spec.qlim[:, 1], size=(500, 3))
    t1, t2, t3 = q.T
    a2, a3, d1 = spec.joints[1].a, spec.joints[2].a, spec.joints[0].d
    planar = a2 * np.cos(t2) + a3 * np.cos(t2 + t3)
    expected = np.stack([np.cos(t1) * planar, np.sin(t1) * planar, d1 + a2 * np.sin(t2) + a3 * np.sin(t2 + t3)], axis=-1)
    np.testing.assert_allclose(forward_kinematics(q, spec), expected, atol=1e-12)


def test_fk_is_batched_over_leading_axes(spec):
    rng = np.random.default_rng(2)
    q = rng.uniform(-1, 1, size=(4, 5, 3))
    hand = forward_kinematics(q, spec)
    assert hand.shape == (4, 5, 3)
    np.testing.assert_array_equal(hand[2, 3], forward_kinematics(q[2, 3], spec))
    assert joint_frames(q, spec).shape == (4, 5, 3, 4, 4)
    with pytest.raises(ValueError, match="shape"):
        forward_kinematics(np.zeros(4), spec)
    with pytest.raises(ValueError, match="shape"):
        joint_frames(np.zeros((2, 2)), spec)


# --- inverse kinematics ------------------------------------------------------------------------


@pytest.mark.parametrize("elbow", ["down", "up"])
@pytest.mark.parametrize(
    "arm",
    [
        ArmSpec(),
        # offsets on every joint and alpha1 = -90°: the same structure, another parametrisation
        ArmSpec(
            joints=(
                DHJoint(a=0.0, d=-0.06, alpha=-np.pi / 2, offset=0.3, qlim=(-2.0, 2.0)),
                DHJoint(a=0.28, d=0.0, alpha=0.0, offset=-0.5, qlim=(-3.0, 2.0)),
                DHJoint(a=0.26, d=0.0, alpha=0.0, offset=0.4, qlim=(-2.5, 2.5)),
            )
        ),
    ],
    ids=["paper", "offsets"],
)
def test_ik_round_trip(arm, elbow):
    rng = np.random.default_rng(3)
    lo, hi = arm.qlim[:, 0], arm.qlim[:, 1]
    q = rng.uniform(lo, hi, size=(6000, 3))
    elbow_angle = q[:, 2] + arm.joints[2].offset
    q = q[elbow_angle >= 0] if elbow == "down" else q[elbow_angle <= 0]
    assert len(q) > 2000
    hand = forward_kinematics(q, arm)
    ik = inverse_kinematics(hand, arm, elbow=elbow)
    # every point came from a configuration on this branch, so the branch must solve it
    assert ik.success.all(), set(ik.reason[~ik.success])
    assert set(ik.reason) == {"ok"}
    np.testing.assert_allclose(forward_kinematics(ik.q, arm), hand, rtol=0, atol=1e-9)
    assert np.all((ik.q >= lo - 1e-12) & (ik.q <= hi + 1e-12))
    solved_elbow = ik.q[:, 2] + arm.joints[2].offset
    assert np.all(solved_elbow >= -1e-12) if elbow == "down" else np.all(solved_elbow <= 1e-12)


def test_ik_both_branches_differ(spec):
    hand = np.array([0.15, 0.38, -0.36])
    down, up = inverse_kinematics(hand, spec, "down"), inverse_kinematics(hand, spec, "up")
    assert down.success and up.success
    assert down.q[2] > 0 > up.q[2]
    np.testing.assert_allclose(forward_kinematics(down.q, spec), hand, atol=1e-12)
    np.testing.assert_allclose(forward_kinematics(up.q, spec), hand, atol=1e-12)


def test_ik_reports_why_it_failed(spec):
    hand = np.array(
        [
            [0.0, 0.0, -0.7],  # 64 cm from the pitch axis, the arm is 54 cm
            [0.0, 0.0, -0.07],  # 1 cm from the pitch axis: closer than |a2 - a3| = 2 cm, fully folded
            [-0.4, 0.0, -0.06],  # within reach, but straight behind: no branch fits the joint limits
            [0.22, 0.02, -0.5],
        ]
    )
    ik = inverse_kinematics(hand, spec)
    assert ik.reason.tolist() == ["out of reach", "too close", "joint limits", "ok"]
    assert ik.success.tolist() == [False, False, False, True]
    assert np.isnan(ik.q[:3]).all() and np.isfinite(ik.q[3]).all()
    assert inverse_kinematics(hand[2], spec, "up").reason == "joint limits"
    # 10 cm from the pitch axis needs the elbow folded beyond its 150° limit
    assert inverse_kinematics(np.array([0.0, 0.10, -0.06]), spec).reason == "joint limits"


def test_ik_bad_input(spec):
    with pytest.raises(ValueError, match="elbow"):
        inverse_kinematics(np.zeros(3), spec, elbow="sideways")
    with pytest.raises(ValueError, match="shape"):
        inverse_kinematics(np.zeros(2), spec)
    # an arm outside the paper's family is solved numerically, with the same result type
    q = np.array([0.3, -0.4, 0.5])
    ik = inverse_kinematics(forward_kinematics(q, GENERAL_SPEC), GENERAL_SPEC)
    assert ik.success and ik.reason == "ok"
    np.testing.assert_allclose(forward_kinematics(ik.q, GENERAL_SPEC), forward_kinematics(q, GENERAL_SPEC), atol=1e-7)


# --- the spec ------------------------------------------------------------------------------------


def test_spec_derived_values(spec):
    assert spec.reach == pytest.approx(0.54)  # the paper's arm length
    np.testing.assert_allclose(spec.shoulder, [0.0, 0.0, -0.06])
    assert spec.max_step == pytest.approx(spec.max_joint_speed * spec.dt)
    assert spec.qlim.shape == (3, 2)
    # the elbow limits (±150°) are the tightest fold: |hand - shoulder| = |a2 + a3 e^{i 150°}|
    a2, a3 = 0.28, 0.26
    assert spec.min_reach == pytest.approx(np.sqrt(a2**2 + a3**2 + 2 * a2 * a3 * np.cos(np.deg2rad(150))))
    # derived from the rows, not copied: another arm gets other values
    longer = ArmSpec(joints=(spec.joints[0], DHJoint(a=0.30, d=0.0, alpha=0.0), spec.joints[2]))
    assert longer.reach == pytest.approx(0.56)


def test_spec_is_frozen_and_round_trips_through_json(spec):
    with pytest.raises(AttributeError):
        spec.dt = 0.1
    other = ArmSpec(joints=GENERAL_SPEC.joints, max_joint_speed=1.0, dt=0.02)
    for arm in (spec, other):
        assert ArmSpec.from_dict(json.loads(json.dumps(arm.to_dict()))) == arm


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(joints=ArmSpec().joints[:2]),
        dict(joints=(DHJoint(0, 0, 0, qlim=(1.0, -1.0)),) + ArmSpec().joints[1:]),
        dict(max_joint_speed=0.0),
        dict(dt=-0.05),
    ],
    ids=["two_joints", "qlim_reversed", "speed_zero", "dt_negative"],
)
def test_spec_rejects_bad_values(kwargs):
    with pytest.raises(ValueError):
        ArmSpec(**kwargs)


# --- Table 3 -------------------------------------------------------------------------------------


def test_table3_positions_reachable_with_margin(spec):
    margin = 0.02
    points = {
        f"{name} {which}": np.array(cm) / 100.0
        for name, (start, goal) in PAPER_TASKS_CM.items()
        for which, cm in (("start", start), ("goal", goal))
    }
    assert len(points) == 4
    for label, p in points.items():
        r = np.linalg.norm(p - spec.shoulder)
        assert r <= spec.reach - margin, f"{label} is {r:.4f} m from the pitch axis, reach {spec.reach}"
        assert r >= spec.min_reach + margin, label
        assert inverse_kinematics(p, spec).success, label
    for name in ("P1", "P2"):
        task = paper_task(name, spec)
        np.testing.assert_allclose(forward_kinematics(np.array(task.start_q), spec), [0.22, 0.02, -0.50], atol=1e-12)
        np.testing.assert_allclose(task.goal, np.array(PAPER_TASKS_CM[name][1]) / 100.0)
    # P2 moves the goal 10 cm in x
    np.testing.assert_allclose(np.subtract(paper_task("P1").goal, paper_task("P2").goal), [0.10, 0.0, 0.0], atol=1e-12)


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("solve", ["analytic", "numerical"])
def test_ik_of_a_hand_at_1e308_is_out_of_reach_without_an_overflow_warning(solve):
    from assistive_arm_gym.sim.ik import numerical_ik

    hands = np.array([[1e308, 0, 0], [1e200, 1e200, 0], [-1e308, 1e308, 1e308], [np.inf, 0, 0], [0.15, 0.38, -0.36]])
    r = inverse_kinematics(hands, ArmSpec()) if solve == "analytic" else numerical_ik(hands, ArmSpec())
    assert list(r.reason[:4]) == ["out of reach"] * 4 and np.isnan(r.q[:4]).all()
    assert r.success[4] and np.allclose(forward_kinematics(r.q[4], ArmSpec()), hands[4], atol=1e-6)
