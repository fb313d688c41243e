"""Deploy in a scene: a motion through the table, a controller whose rollout touches it and a broken scene
file each exit 2 with a clear line, and nothing reaches the emulated board."""

from __future__ import annotations

import numpy as np

from assistive_arm_gym.sim.arm import ArmSpec
from assistive_arm_gym.sim.ik import inverse_kinematics
from assistive_arm_gym.sim.tasks import paper_task
from tests.hardware.helpers import FAST, JOINTS, make_emulator, run_cli, write_calibration, write_csv
from tests.helpers import ROOT

TABLE = ROOT / "examples" / "scenes" / "table.toml"


def _straight_to_p1(n: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """The hand along the straight line from Table 3's start to P1 (elbow-down poses), 3 s: through the table's edge."""
    p1 = paper_task("P1")
    start = np.array([0.22, 0.02, -0.50])
    line = start + np.linspace(0.0, 1.0, n)[:, None] * (np.array(p1.goal) - start)
    return np.linspace(0.0, 3.0, n), inverse_kinematics(line, ArmSpec()).q


def _deploy(tmp_path, capsys, *args, joints=JOINTS) -> tuple[int, bytes, str]:
    cal = write_calibration(tmp_path / "cal.toml", "ssc32", joints)
    with make_emulator("ssc32") as emu:
        rc = run_cli(["--calibration", cal, "--port", emu.port, *FAST, *map(str, args)])
        raw, _ = emu.snapshot()
    return rc, raw, capsys.readouterr().err


def test_a_trajectory_through_the_table_is_refused_naming_the_part_and_the_box(tmp_path, capsys):
    t, q = _straight_to_p1()
    csv = write_csv(tmp_path / "through.csv", t, q)
    rc, raw, err = _deploy(tmp_path, capsys, "--trajectory", csv, "--scene", TABLE)
    assert rc == 2 and raw == b"", err
    assert "nothing was sent" in err and "touches box 'table'" in err and "the hand" in err and "input t = " in err
    # The same motion without the scene is played (the check is the scene's, not another one).
    rc, raw, err = _deploy(tmp_path, capsys, "--trajectory", csv)
    assert rc == 0 and raw, err


def test_a_controller_whose_rollout_touches_the_table_is_refused(tmp_path, capsys):
    # The classical reference along the straight line: the rollout the player would play goes through the table.
    rc, raw, err = _deploy(tmp_path, capsys, "--reference", "cartesian", "--goal", 0.15, 0.38, -0.36, "--scene", TABLE)
    assert rc == 2 and raw == b"" and "touches box 'table'" in err, err


def test_a_degenerate_scene_file_is_refused_in_one_line(tmp_path, capsys):
    bad = tmp_path / "flat.toml"
    bad.write_text('[[boxes]]\nname = "flat"\ncenter = [0, 0.5, -0.5]\nsize = [1, 1, 0]\n')
    t, q = _straight_to_p1()
    rc, raw, err = _deploy(tmp_path, capsys, "--trajectory", write_csv(tmp_path / "m.csv", t, q), "--scene", bad)
    assert rc == 2 and raw == b""
    assert len(err.strip().splitlines()) == 1 and "at least 1 mm" in err and str(bad) in err


def test_a_checked_via_controller_goes_around_the_table_and_needs_the_scene(tmp_path, capsys):
    import torch

    from assistive_arm_gym import FFNN, FFNNArch, save_controller

    net = FFNN(FFNNArch("paper", 2, action_mode="checked_via"))
    with torch.no_grad():
        net.set_flat(np.zeros(net.arch.n_params))  # u = 0: the straight line in joint space, through the table to P1
    path = save_controller(tmp_path / "around", net)
    p1 = paper_task("P1")
    goal = [str(x) for x in p1.goal]
    # Without the scene its motion is not the one it was checked for: refused before anything is sent.
    rc, raw, err = _deploy(tmp_path, capsys, "--controller", path, "--goal", *goal)
    assert rc == 2 and raw == b"" and "checks its path against a scene" in err and "--scene" in err, err
    # In the scene the filter takes a via point whose path clears the table; deploy's own check passes it
    # (the way over the table bends the elbow farther than the other tests' calibration reaches).
    wide = {**JOINTS, "lower_arm": (1500, 400.0, True)}
    rc, raw, err = _deploy(tmp_path, capsys, "--controller", path, "--goal", *goal, "--scene", TABLE, joints=wide)
    assert rc == 0 and raw, err
