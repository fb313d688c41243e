"""Arm files (TOML) and URDF import: any 3-DOF D-H arm, read back equal, refused with one clear line."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from assistive_arm_gym.arm import ArmSpec, forward_kinematics
from assistive_arm_gym.commands.urdf import main as urdf_main
from assistive_arm_gym.ik import inverse_kinematics, numerical_ik
from assistive_arm_gym.indicators import HV_SCALE, hv_scale
from assistive_arm_gym.tasks import Workspace, make_run_tasks, paper_task, reachable_paper_tasks

ARMS = Path(__file__).parents[1] / "examples" / "arms"
EXAMPLES = sorted(p for p in ARMS.glob("*.toml") if not p.name.endswith(".calibration.toml"))


def test_the_examples_are_the_paper_arm_and_two_of_real_world_size():
    names = {p.stem: ArmSpec.from_file(p) for p in EXAMPLES}
    assert set(names) == {"paper", "desktop", "large"}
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
        robot.update_cfg(dict(zip(names, q)))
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
        assert set(num.reason[~num.success]) <= {"out of reach", "joint limits"}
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
        ("max_joint_speed = 2.0", "max_joint_speed = [2.0, 2.0, 2.0]", "per-joint speeds are not supported"),
        ("dt = 0.05", "dt = -0.05", "dt must be positive"),
        ("dt = 0.05", "dt = nan", "dt must be a finite number"),
        ("dt = 0.05", "dt = true", "dt must be a finite number"),
        ("home = [0.0, 1.2, -1.5]", "home = [0.0, 2.0, -1.5]", "outside the limits of joint 2"),
        ("home = [0.0, 1.2, -1.5]", "hmoe = [0.0, 1.2, -1.5]", "unknown key 'hmoe' (did you mean 'home'?)"),
        ("a = 0.12", "lenght = 0.12", "unknown key 'lenght'"),
        ("alpha = 0.0", "", "missing 'alpha'"),
        ("z = [0.0, 0.24]", "z = [0.3, 0.24]", "workspace z range [0.3, 0.24] m must have low < high"),
        ('name = "desktop"', "name = 3", "name must be a non-empty string"),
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
