"""Input files that are not files: a FIFO (which would block a plain read for good), a device
(``/dev/zero`` never ends), a symlink to one, a directory, a file past its size cap; a URDF whose
chain loops; a whole number of hundreds of digits. Each reader refuses them at once, in one line."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from assistive_arm_gym.hardware.calibrate import from_lerobot
from assistive_arm_gym.hardware.calibration import load_calibration
from assistive_arm_gym.hardware.trajectory import read_trajectory_csv
from assistive_arm_gym.policies.network import read_controller
from assistive_arm_gym.rl.hyperparams import load_hyperparams
from assistive_arm_gym.rundir.files import read_csv, read_json
from assistive_arm_gym.sim.arm import ArmSpec
from assistive_arm_gym.sim.scene import Scene
from tests.helpers import ROOT

READERS = {
    "LeRobot calibration": lambda p: from_lerobot(p, ArmSpec.from_file(ROOT / "examples" / "arms" / "so101.toml")),
    "hyperparameter file": load_hyperparams,
    "arm file": ArmSpec.from_file,
    "URDF": ArmSpec.from_urdf,
    "scene": Scene.from_file,
    "calibration": load_calibration,
    "trajectory": read_trajectory_csv,
    "run JSON": read_json,
    "run CSV": read_csv,
}


def _special(tmp_path: Path, kind: str) -> Path:
    if kind == "fifo":
        os.mkfifo(tmp_path / "fifo")
        return tmp_path / "fifo"
    if kind == "dev_zero":
        return Path("/dev/zero")
    if kind == "symlink_to_urandom":
        (tmp_path / "link").symlink_to("/dev/urandom")
        return tmp_path / "link"
    if kind == "directory":
        return tmp_path
    big = tmp_path / "big"
    with big.open("wb") as f:  # sparse: past every cap without writing it
        f.truncate(65 * (1 << 20))
    return big


@pytest.mark.timeout(10)
@pytest.mark.parametrize("kind", ["fifo", "dev_zero", "symlink_to_urandom", "directory", "too_large"])
@pytest.mark.parametrize("reader", list(READERS))
def test_a_special_or_huge_input_file_is_refused_at_once(tmp_path, reader, kind):
    path = _special(tmp_path, kind)
    with pytest.raises(ValueError) as info:
        READERS[reader](path)
    text = str(info.value)
    assert str(path) in text and "\n" not in text, text
    expected = "more than" if kind == "too_large" else ("a FIFO" if kind == "fifo" else "not a file")
    assert expected in text, text


JOINT = '<joint name="{}" type="fixed"><parent link="{}"/><child link="{}"/></joint>'


@pytest.mark.timeout(20)
@pytest.mark.parametrize("loop", ["l2", "l1"])  # back to an earlier link, or a link its own child
def test_a_urdf_whose_chain_loops_is_refused_at_once(tmp_path, loop):
    if loop == "l2":
        links, joints = ("base", "l1", "l2"), [("j0", "base", "l1"), ("j1", "l1", "l2"), ("j2", "l2", "l1")]
    else:
        links, joints = ("base", "l1"), [("j0", "base", "l1"), ("j1", "l1", "l1")]
    urdf = tmp_path / "loop.urdf"
    body = "".join(f'<link name="{n}"/>' for n in links) + "".join(JOINT.format(*j) for j in joints)
    urdf.write_text(f'<robot name="loop">{body}</robot>')
    argv = ["urdf", "--from-urdf", str(urdf), "--out", str(tmp_path / "a.toml")]
    proc = subprocess.run([sys.executable, "-m", "assistive_arm_gym.commands", *argv], capture_output=True, text=True, timeout=15)
    assert proc.returncode == 2 and "the chain loops" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr


@pytest.mark.timeout(30)
def test_deploy_refuses_a_fifo_calibration_and_trajectory_without_hanging(tmp_path):
    os.mkfifo(tmp_path / "cal.toml")
    os.mkfifo(tmp_path / "motion.csv")
    cal_ok = ROOT / "deploy" / "calibration.example.toml"
    for cal, traj in ((tmp_path / "cal.toml", ROOT / "examples" / "motion.csv"), (cal_ok, tmp_path / "motion.csv")):
        argv = ["deploy", "--calibration", str(cal), "--trajectory", str(traj), "--dry-run"]
        proc = subprocess.run(
            [sys.executable, "-m", "assistive_arm_gym.commands", *argv], capture_output=True, text=True, timeout=20
        )
        assert proc.returncode == 2 and "a FIFO, not a file" in proc.stderr, proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(digits=st.integers(20, 5000), where=st.sampled_from(["arm", "scene", "calibration", "run JSON"]))
def test_a_whole_number_beyond_64_bits_is_one_line_wherever_it_is_read(tmp_path, digits, where):
    big = "9" * digits
    arms, scenes = ROOT / "examples" / "arms", ROOT / "examples" / "scenes"
    if where == "arm":
        path = tmp_path / "arm.toml"
        path.write_text((arms / "desktop.toml").read_text().replace("dt = 0.05", f"dt = {big}"))
    elif where == "scene":
        path = tmp_path / "scene.toml"
        path.write_text((scenes / "table.toml").read_text() + f"\nextra = {big}\n")
    elif where == "calibration":
        path = tmp_path / "cal.toml"
        path.write_text((arms / "so101.calibration.toml").read_text().replace("rate_hz = 50", f"rate_hz = {big}"))
    else:
        path = tmp_path / "config.json"
        path.write_text(f'{{"config": {{"seed": {big}}}}}')
    reader = {"arm": ArmSpec.from_file, "scene": Scene.from_file, "calibration": load_calibration, "run JSON": read_json}[where]
    with pytest.raises(ValueError) as info:
        reader(path)
    text = str(info.value)
    assert "fit in 64 bits" in text and "\n" not in text and len(text) < 400, text


@pytest.mark.parametrize("direction", ["to URDF", "from URDF", "through a link"])
def test_urdf_refuses_to_write_over_the_file_it_reads(tmp_path, direction):
    from assistive_arm_gym.commands.urdf import main as urdf

    arm = tmp_path / "a.toml"
    arm.write_text((ROOT / "examples" / "arms" / "desktop.toml").read_text())
    assert urdf(["--arm", str(arm), "--out", str(tmp_path / "a.urdf")]) == 0
    source = arm if direction != "from URDF" else tmp_path / "a.urdf"
    before = source.read_bytes()
    out = source
    if direction == "through a link":
        (tmp_path / "link.toml").symlink_to(arm)
        out = tmp_path / "link.toml"
    argv = (
        ["--arm", str(source), "--out", str(out)] if source.suffix == ".toml" else ["--from-urdf", str(source), "--out", str(out)]
    )
    assert urdf(argv) == 2
    assert source.read_bytes() == before  # the input is untouched


LONG_CELLS = ["1" * 200_000, '"' + "x" * 200_000 + '"']


# a NUL is text to the generic run-file reader (the reader of a column says it is no number)
@pytest.mark.parametrize(
    "reader, cell", [("run CSV", c) for c in LONG_CELLS] + [("trajectory", c) for c in [*LONG_CELLS, "1\x00"]]
)
def test_a_csv_cell_past_the_csv_modules_limit_or_a_nul_is_one_line(tmp_path, reader, cell):
    path = tmp_path / "m.csv"
    path.write_text(f"t,q1,q2,q3\n0,{cell},0,0\n")
    with pytest.raises(ValueError) as info:
        READERS[reader](path)
    text = str(info.value)
    assert str(path) in text and "\n" not in text and len(text) < 400, text


@pytest.mark.parametrize("text", ["[" * 100_000 + "]" * 100_000, '{"shoulder_pan": {"id": NaN}}', '{"a": ' + "9" * 400 + "}"])
def test_a_lerobot_calibration_is_read_strictly(tmp_path, text):
    path = tmp_path / "lerobot.json"
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        READERS["LeRobot calibration"](path)
    assert "not a readable LeRobot calibration JSON" in str(info.value) and "\n" not in str(info.value)


@pytest.mark.timeout(10)
@pytest.mark.parametrize("kind", ["fifo", "dev_zero", "symlink_to_urandom"])  # a directory is a run to pick from
def test_a_special_controller_file_is_refused_at_once(tmp_path, kind):
    path = _special(tmp_path, kind)
    with pytest.raises(ValueError) as info:
        read_controller(path)
    assert str(info.value) == f"{path}: {'a FIFO' if kind == 'fifo' else 'a character device'}, not a file; not a controller file"
