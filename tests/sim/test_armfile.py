"""Arm files (TOML) and URDF import: any 3-DOF D-H arm, read back equal, refused with one clear line."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from assistive_arm_gym.commands.urdf import main as urdf_main
from assistive_arm_gym.evaluation.indicators import HV_SCALE, hv_scale
from assistive_arm_gym.sim.arm import ArmSpec, forward_kinematics, wrist_angle
from assistive_arm_gym.sim.ik import inverse_kinematics, numerical_ik
from assistive_arm_gym.sim.tasks import Workspace, make_run_tasks, paper_task, reachable_paper_tasks

ARMS = Path(__file__).parents[2] / "examples" / "arms"
EXAMPLES = sorted(p for p in ARMS.glob("*.toml") if not p.name.endswith(".calibration.toml"))


def test_the_examples_are_the_paper_arm_and_two_of_real_world_size():
    names = {p.stem: ArmSpec.from_file(p) for p in EXAMPLES}
    assert set(names) == {"paper", "desktop", "large", "so101", "open_manipulator_x"}  # the last two: tests/sim/test_wrist.py
    assert names["paper"] == ArmSpec()  # the file is the default arm, exactly
    assert names["desktop"].reach == pytest.approx(0.24) and np.allclose(np.abs(names["desktop"].qlim), np.pi / 2)
    assert names["large"].reach > ArmSpec().reach
    assert np.ptp(names["large"].qlim, axis=1).max() < np.ptp(ArmSpec().qlim, axis=1).max()  # narrower limits
    # P1 and P2 are refused with the reach on an arm that cannot reach them
    assert tuple(reachable_paper_tasks(names["desktop"])) == () and tuple(reachable_paper_tasks(names["large"])) == ("P1",)
    with pytest.raises(ValueError, match=r"out of arm 'desktop''s reach .* it reaches 0\.170\.\.0\.240 m"):
        paper_task("P1", names["desktop"])


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_file_and_urdf_round_trips_give_the_spec_back(path, tmp_path):
    spec = ArmSpec.from_file(path)
    assert ArmSpec.from_file(spec.to_file(tmp_path / "again.toml")) == spec
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(spec.to_urdf())
    assert ArmSpec.from_urdf(urdf) == spec
    assert urdf_main(["--arm", str(path), "--out", str(tmp_path / "cli.urdf")]) == 0
    assert urdf_main(["--from-urdf", str(tmp_path / "cli.urdf"), "--out", str(tmp_path / "cli.toml")]) == 0
    assert ArmSpec.from_file(tmp_path / "cli.toml") == spec


@pytest.mark.skipif(importlib.util.find_spec("yourdfpy") is None, reason="yourdfpy comes with the [gui] extra")
@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_fk_of_the_file_equals_the_urdfs(path, tmp_path):
    import yourdfpy

    spec = ArmSpec.from_file(path)
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(spec.to_urdf())
    robot = yourdfpy.URDF.load(str(urdf))
    names = [j.name or f"joint{i + 1}" for i, j in enumerate(spec.joints)]
    rng = np.random.default_rng(0)
    for q in rng.uniform(spec.qlim[:, 0], spec.qlim[:, 1], size=(50, 3)):
        cfg = dict(zip(names, q))
        if spec.wrist is not None:  # the URDF's fourth joint, at the angle the wrist's rule gives it
            cfg[spec.wrist.name] = float(wrist_angle(q, spec))
        robot.update_cfg(cfg)
        np.testing.assert_allclose(robot.get_transform("hand")[:3, 3], forward_kinematics(q, spec), atol=1e-9)


def test_numerical_ik_agrees_with_the_analytic_solution_where_both_apply():
    for path in EXAMPLES:
        spec = ArmSpec.from_file(path)
        q = np.random.default_rng(1).uniform(spec.qlim[:, 0], spec.qlim[:, 1], size=(300, 3))
        hand = forward_kinematics(q, spec)
        ana, num = inverse_kinematics(hand, spec), numerical_ik(hand, spec)
        assert num.success.mean() >= ana.success.mean() - 0.02  # the analytic one keeps one elbow branch
        both = ana.success & num.success
        np.testing.assert_allclose(forward_kinematics(num.q[both], spec), hand[both], atol=1e-6)
        np.testing.assert_allclose(forward_kinematics(ana.q[both], spec), hand[both], atol=1e-9)
        assert set(num.reason[~num.success]) <= {"out of reach", "joint limits", "wrist limits"}
    far = numerical_ik(np.array([2.0, 0.0, 0.0]), ArmSpec())
    assert not far.success and far.reason == "out of reach" and np.isnan(far.q).all()


def test_everything_is_sized_by_the_arm():
    paper = ArmSpec()
    assert Workspace.for_arm(paper) == Workspace()  # the paper's tasks and front stay as they were
    np.testing.assert_array_equal(hv_scale(paper), HV_SCALE)
    large = ArmSpec.from_file(ARMS / "large.toml")
    ws = Workspace.for_arm(large)
    assert ws.distance_range[1] > Workspace().distance_range[1] and ws.z_range[0] < Workspace().z_range[0]
    assert hv_scale(large)[1] == pytest.approx(large.reach / 0.54)
    desktop = ArmSpec.from_file(ARMS / "desktop.toml")
    train, held = make_run_tasks(0, 4, 50, spec=desktop, cover=True)
    assert all(t.name != "P1" for t in train)  # it cannot reach P1: all its training tasks are its own
    for t in train + held:
        assert np.all(np.asarray(t.goal)[2] >= 0.0)  # above its table, in its file's [workspace]
        assert inverse_kinematics(np.asarray(t.goal), desktop).success


GOOD = ARMS / "desktop.toml"


def _bad(tmp_path: Path, old: str, new: str) -> Path:
    text = GOOD.read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(
    "old, new, message",
    [
        ('[[joints]]\nname = "lower_arm"', '[[nope]]\nname = "lower_arm"', "unknown key 'nope'"),
        ("qlim = [-1.5707963267948966, 1.5707963267948966]", "qlim = [1.0, -1.0]", "qlim [1, -1] rad must have lower < upper"),
        ("max_joint_speed = 2.0", "max_joint_speed = 0.0", "max_joint_speed must be positive"),
        ("max_joint_speed = 2.0", "max_joint_speed = [2.0, 2.0]", "one value for every joint, or three (base to hand), got 2"),
        ("max_joint_speed = 2.0", "max_joint_speed = [2.0, 0.0, 2.0]", "max_joint_speed must be positive, got 0"),
        ("max_joint_speed = 2.0", "max_joint_speed = [2.0, nan, 2.0]", "max_joint_speed[1] must be a finite number"),
        ("dt = 0.05", "dt = -0.05", "dt must be positive"),
        ("dt = 0.05", "dt = nan", "dt must be a finite number"),
        ("dt = 0.05", "dt = true", "dt must be a finite number"),
        ("home = [0.0, 1.2, -1.5]", "home = [0.0, 2.0, -1.5]", "outside the limits of joint 2"),
        ("home = [0.0, 1.2, -1.5]", "hmoe = [0.0, 1.2, -1.5]", "unknown key 'hmoe' (did you mean 'home'?)"),
        ("a = 0.12", "lenght = 0.12", "unknown key 'lenght'"),
        ("alpha = 0.0", "", "missing 'alpha'"),
        ("z = [0.0, 0.24]", "z = [0.3, 0.24]", "workspace z range [0.3, 0.24] m must have low < high"),
        ('name = "desktop"', "name = 3", "name must be 1-64 of the characters A-Z a-z 0-9 _ - ."),
        ('name = "desktop"', 'name = "desk\\"top"', "got 'desk\"top'"),
        ('name = "shoulder"', 'name = "sh<x"', "joint 1 name must be 1-64"),
        ('name = "shoulder"', 'name = "sh\\u0007"', "got 'sh\\x07'"),
        ('name = "upper_arm"', 'name = "shoulder"', "'shoulder' is given twice"),
        ("dt = 0.05", "dt = = 0.05", "not a TOML arm file"),
    ],
)
def test_a_bad_arm_file_is_refused_with_one_line(tmp_path, capsys, old, new, message):
    path = _bad(tmp_path, old, new)
    with pytest.raises(ValueError) as exc:
        ArmSpec.from_file(path)
    text = str(exc.value)
    assert text.startswith(f"{path}:") and message in text and "\n" not in text, text
    from assistive_arm_gym.commands.train import main as train_main

    out = tmp_path / "run"
    assert train_main(["--quick", "--arm", str(path), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1] and not out.exists()  # nothing written


def test_chains_that_are_not_three_joints_or_have_no_reach_are_refused(tmp_path):
    text = GOOD.read_text()
    two = text[: text.rindex("[[joints]]")] + "[workspace]" + text.split("[workspace]")[1]
    (tmp_path / "two.toml").write_text(two)
    with pytest.raises(ValueError, match="an arm has 3 joints: three \\[\\[joints\\]\\] tables, base to hand, got 2"):
        ArmSpec.from_file(tmp_path / "two.toml")
    flat = text.replace("a = 0.12", "a = 0.0").replace("d = 0.1\n", "d = 0.0\n")
    (tmp_path / "flat.toml").write_text(flat)
    with pytest.raises(ValueError, match="has no reach"):
        ArmSpec.from_file(tmp_path / "flat.toml")
    with pytest.raises(ValueError, match="no such arm file"):
        ArmSpec.from_file(tmp_path / "none.toml")


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda u: u.replace('type="revolute"', 'type="prismatic"', 1), "only revolute, continuous and fixed joints"),
        (lambda u: u.replace('<axis xyz="0 0 1"/>', '<axis xyz="1 0 0"/>', 1), "turns about [1.0, 0.0, 0.0]"),
        (lambda u: u.replace('rpy="1.5707963267948966 0.0 0.0"', 'rpy="1.5707963267948966 0.3 0.0"', 1), "is not a D-H row"),
        (lambda u: u.replace("<robot", "<robut", 1).replace("</robot>", "</robut>"), "not <robot>"),
        (lambda u: u[: len(u) // 2], "not a URDF"),
        (lambda u: u.replace('xyz="0.0 0.0 -0.06"', 'xyz="0.0 0.0 -0_06"', 1), "is not 3 finite decimal numbers"),
    ],
)
def test_a_urdf_that_does_not_map_to_dh_rows_is_refused(tmp_path, capsys, edit, message):
    urdf = ArmSpec().to_urdf()
    assert 'rpy="1.5707963267948966 0.0 0.0"' in urdf
    path = tmp_path / "x.urdf"
    path.write_text(edit(urdf))
    with pytest.raises(ValueError, match=None) as exc:
        ArmSpec.from_urdf(path)
    assert message in str(exc.value), str(exc.value)
    assert urdf_main(["--from-urdf", str(path), "--out", str(tmp_path / "x.toml")]) == 2
    assert message in capsys.readouterr().err and not (tmp_path / "x.toml").exists()


PER_JOINT = (1.0, 2.0, 3.0)  # rad/s, base to hand: a slow base servo, a fast wrist


def _per_joint_arm(tmp_path: Path) -> Path:
    path = tmp_path / "per_joint.toml"
    path.write_text(GOOD.read_text().replace("max_joint_speed = 2.0", f"max_joint_speed = {list(PER_JOINT)}", 1))
    return path


def test_per_joint_speeds_round_trip_and_bound_each_joint_in_every_action_mode(tmp_path):
    import gymnasium as gym

    spec = ArmSpec.from_file(_per_joint_arm(tmp_path))
    assert spec.max_joint_speed == PER_JOINT and spec.max_step == pytest.approx(np.array(PER_JOINT) * spec.dt)
    assert ArmSpec.from_file(spec.to_file(tmp_path / "again.toml")) == spec
    (tmp_path / "arm.urdf").write_text(spec.to_urdf())
    assert ArmSpec.from_urdf(tmp_path / "arm.urdf") == spec
    assert ArmSpec(max_joint_speed=(2.0, 2.0, 2.0)) == ArmSpec(max_joint_speed=2.0)  # three equal speeds are one
    rng = np.random.default_rng(0)
    for mode in ("joint", "hand_velocity", "minimum_jerk"):
        env = gym.make("AssistiveArmReach-v0", spec=spec, action_mode=mode, obs_mode="joints")
        _, info = env.reset(seed=1)
        moved = np.zeros(3)
        for _ in range(30):
            q = info["q"]
            action = np.ones(3) if mode == "joint" else rng.uniform(-1, 1, 3)
            _, _, terminated, truncated, info = env.step(action.astype(np.float32))
            step = np.abs(info["q"] - q)
            assert np.all(step <= spec.max_step * (1 + 1e-6)), (mode, step / spec.max_step)
            moved = np.maximum(moved, step / spec.max_step)
            if terminated or truncated:
                _, info = env.reset()
        if mode == "joint":  # full increments: every joint at its own limit, not the slowest one's
            assert moved == pytest.approx(np.ones(3), rel=1e-6)
        env.close()


def test_per_joint_speeds_in_the_reference_and_deploy(tmp_path, capsys):
    from assistive_arm_gym.commands.deploy import main as deploy_main
    from assistive_arm_gym.evaluation.reference import MinimumJerkPlanner
    from assistive_arm_gym.sim.tasks import sample_tasks
    from tests.hardware.helpers import write_csv

    arm = _per_joint_arm(tmp_path)
    spec = ArmSpec.from_file(arm)
    tasks = sample_tasks(np.random.default_rng(0), 40, spec)
    plan = MinimumJerkPlanner("joint", steps=4, spec=spec).plan(
        np.array([t.start_q for t in tasks]), np.array([t.goal for t in tasks])
    )
    ratio = (np.abs(np.diff(plan, axis=1)) / spec.max_step).max(axis=(0, 1))
    assert ratio.max() <= 1 + 1e-9 and ratio.max() > 0.99  # stretched until the slowest-to-arrive joint is at its limit
    # deploy: the wrist at 2.5 rad/s is within its 3 rad/s; the base at 1.5 rad/s is above its 1 rad/s
    cal = ARMS / "desktop.calibration.toml"
    home = np.array(spec.home)
    t = np.linspace(0.0, 0.4, 9)
    wrist = write_csv(tmp_path / "wrist.csv", t, home + np.outer(t, [0.0, 0.0, 2.5]))
    base = write_csv(tmp_path / "base.csv", t, home + np.outer(t, [1.5, 0.0, 0.0]))
    common = ["--calibration", str(cal), "--arm", str(arm), "--dry-run", "--quiet", "--settle", "0"]
    assert deploy_main([*common, "--trajectory", str(wrist)]) == 0
    assert deploy_main([*common, "--trajectory", str(base)]) == 2
    err = capsys.readouterr().err
    assert "q1 (shoulder) needs up to 1.500 rad/s" in err and "joint speed limit 1.000 rad/s" in err
    # the scalar file (2 rad/s for every joint) refuses the wrist motion
    assert deploy_main([*common[:2], "--arm", str(GOOD), *common[4:], "--trajectory", str(wrist)]) == 2
    assert "joint speed limit 2.000 rad/s" in capsys.readouterr().err
