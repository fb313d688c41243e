"""Closed-loop play on the bus-servo emulators: deploy writes the goals and reads the servos every
period, plays a motion inside its tolerances, and stops on every fault within two periods, naming
it, with nothing of the rest of the plan sent and nothing lost from the trace."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import pytest

from assistive_arm_gym.commands.deploy import main as deploy
from assistive_arm_gym.commands.report import main as report
from assistive_arm_gym.hardware.calibration import COUNTS_PER_RAD, load_calibration
from assistive_arm_gym.hardware.closed_loop import EXIT_OFF_PATH
from assistive_arm_gym.hardware.emulator import make_emulator
from assistive_arm_gym.hardware.player import EXIT_BOARD, EXIT_OK, EXIT_REJECTED
from assistive_arm_gym.rundir.columns import MEASURED_COLUMNS
from assistive_arm_gym.sim.arm import ArmSpec
from tests.helpers import ROOT

ARM = ROOT / "examples" / "arms" / "desktop.toml"
HOME = ArmSpec.from_file(ARM).home
GOAL = ("0.18", "0.05", "0.12")
RATE_HZ = 10  # a period long enough that an emulator thread late on a loaded machine is not a silent servo
BOARDS = ("feetech", "dynamixel")


def write_bus_calibration(path: Path, board: str, rate_hz: float = RATE_HZ, **top) -> Path:
    joints = "".join(
        f"[joints.{name}]\nid = {i + 1}\nzero = 2048\nmin = 1024\nmax = 3072\n\n"
        for i, name in enumerate(("shoulder", "upper_arm", "lower_arm"))
    )
    extra = "".join(f"{k} = {v!r}\n".replace("'", '"') for k, v in top.items())
    path.write_text(f'board = "{board}"\nrate_hz = {rate_hz}\n{extra}\n{joints}', encoding="utf-8")
    return path


def at_home() -> dict[int, int]:
    return {i + 1: round(2048 + COUNTS_PER_RAD * q) for i, q in enumerate(HOME)}


def read_trace(path: Path) -> list[dict]:
    with path.open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert rows and list(rows[0]) == MEASURED_COLUMNS
    return rows


def play(tmp_path, board, emu, *extra):
    cal = write_bus_calibration(tmp_path / "cal.toml", board)
    log = tmp_path / "play.log"
    argv = ["--calibration", cal, "--arm", ARM, "--reference", "joint", "--reference-steps", "20", "--goal", *GOAL]
    rc = deploy([str(a) for a in (*argv, "--port", emu.port, "--log", log, "--settle", "0.3", *extra)])
    return rc, log.with_suffix(".measured.csv")


@pytest.mark.parametrize("board", BOARDS)
def test_a_reference_motion_plays_closed_loop_inside_its_tolerances(tmp_path, board, capsys):
    with make_emulator(board, ids=(1, 2, 3), positions=at_home()) as emu:
        rc, trace_path = play(tmp_path, board, emu)
    out = capsys.readouterr()
    assert rc == EXIT_OK, out.err
    assert "every joint within its tolerances; holding the last pose, torque on" in out.out
    rows = read_trace(trace_path)
    cmd = np.array([[float(r[f"q{i}_cmd"]) for i in (1, 2, 3)] for r in rows])
    meas = np.array([[float(r[f"q{i}"]) for i in (1, 2, 3)] for r in rows])
    played = [k for k, r in enumerate(rows) if r["segment"] == "trajectory"]
    assert len(played) > 5 and np.ptp(cmd[played], axis=0).max() > 0.2  # the arm really moved
    # each period's measurement against the previous command, as deploy checks it: inside 0.2 rad
    lag = np.abs(meas[played[1:]] - cmd[[k - 1 for k in played[1:]]])
    assert lag.max() < 0.2
    assert np.abs(meas[-1] - cmd[-1]).max() <= 0.05  # the goal tolerance
    assert report(["--measured", str(trace_path), "--out", str(tmp_path / "figs")]) == 0
    assert (tmp_path / "figs" / "play.measured.png").stat().st_size > 10_000
    assert report(["--measured", str(tmp_path / "cal.toml")]) == 2  # not a trace: one line, exit 2


def _inject_on_goal(emu, n: int, fault: str):
    """Give servo 2 ``fault`` when the ``n``-th goal write of the plan arrives; returns the events seen then."""
    state = {"goals": 0, "at": None}

    def on_event(ev):
        if ev.kind == "sync_write" and state["at"] is None:
            state["goals"] += 1
            if state["goals"] == n:
                state["at"] = len(emu.events)
                if fault == "corrupt":
                    emu.corrupt = emu.queries
                else:
                    emu.inject(fault, 2)

    emu.on_event = on_event
    return state


FAULTS = {
    "stall": (EXIT_OFF_PATH, r"q2 \(upper_arm, servo 2\) measures 100 % of its rated load"),
    "error": (EXIT_BOARD, r"servo 2 reports"),
    "silent": (EXIT_BOARD, r"no status packet from servo 2"),
    "corrupt": (EXIT_BOARD, r"garbled status packet from servo \d"),
    "duplicate": (EXIT_BOARD, r"garbled status packet from servo 2"),
}


@pytest.mark.parametrize("fault", list(FAULTS))
@pytest.mark.parametrize("board", BOARDS)
def test_every_fault_stops_within_two_periods_and_sends_no_more_of_the_plan(tmp_path, board, fault, capsys):
    code, message = FAULTS[fault]
    with make_emulator(board, ids=(1, 2, 3), positions=at_home()) as emu:
        state = _inject_on_goal(emu, 8, fault)  # the settle holds 4 periods: this is mid-motion
        rc, trace_path = play(tmp_path, board, emu)
    err = capsys.readouterr().err
    assert rc == code, err
    assert len(err.strip().splitlines()) == 1
    assert re.search(message, err), err
    assert state["at"] is not None
    after = [ev for ev in emu.events[state["at"] :] if ev.kind == "sync_write"]
    # at most two more of the plan's goals, then the hold where the servos are (a silent one keeps its own)
    assert len(after) <= 3, [ev.detail for ev in after]
    rows = read_trace(trace_path)
    steps = [int(r["step"]) for r in rows if int(r["step"]) >= 0]
    assert steps == list(range(len(steps)))  # every period measured is in the trace, in order
    assert steps[-1] <= 8 + 2


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda s: s.replace("id = 3", "id = 2"), "servo id 2 is used by both upper_arm and lower_arm"),
        (lambda s: s.replace("zero = 2048", "zero = 5000", 1), "beyond the servo's positions 0..4095"),
        (lambda s: s.replace("min = 1024", "min = 3500", 1), "min = 3500 must be below max = 3072 counts"),
        (lambda s: s.replace("max = 3072", "max = 2500", 1), "outside the calibration's range 1024..2500"),
        (lambda s: s.replace("id = 1\n", "id = 300\n"), "id must be a servo id 0..252"),
    ],
)
def test_bad_bus_calibrations_are_one_line_and_nothing_is_sent(tmp_path, edit, message, capsys):
    path = write_bus_calibration(tmp_path / "cal.toml", "feetech")
    path.write_text(edit(path.read_text()))
    with make_emulator("feetech", ids=(1, 2, 3), positions=at_home()) as emu:
        rc = deploy(["--calibration", str(path), "--arm", str(ARM), "--reference", "joint", "--goal", *GOAL, "--port", emu.port])
        events = list(emu.events)
    err = capsys.readouterr().err
    assert rc == EXIT_REJECTED and message in err and len(err.strip().splitlines()) == 1, err
    assert events == []  # not even a ping


@pytest.mark.parametrize("other", ["ssc32", "dynamixel"])
def test_a_port_that_is_not_this_servo_bus_is_one_line_exit_2(tmp_path, other, capsys):
    with make_emulator(other, **({"ids": (1, 2, 3), "positions": at_home()} if other == "dynamixel" else {})) as emu:
        rc, _ = play(tmp_path, "feetech", emu)
    err = capsys.readouterr().err
    assert rc == EXIT_REJECTED and len(err.strip().splitlines()) == 1, err
    assert "no feetech servo answers" in err and "nothing was written" in err


def test_an_unknown_servo_id_and_an_arm_away_from_home_write_nothing(tmp_path, capsys):
    with make_emulator("feetech", ids=(1, 2, 4), positions=at_home()) as emu:
        rc, _ = play(tmp_path, "feetech", emu)
        writes = [ev for ev in emu.events if ev.kind in ("sync_write", "write")]
    err = capsys.readouterr().err
    assert rc == EXIT_REJECTED and "no status packet from servo 3" in err and "nothing was written" in err and writes == []
    with make_emulator("feetech", ids=(1, 2, 3), positions=at_home(), duplicate=(2,)) as emu:  # two servos on id 2
        rc, _ = play(tmp_path, "feetech", emu)
        writes = [ev for ev in emu.events if ev.kind in ("sync_write", "write")]
    err = capsys.readouterr().err
    assert rc == EXIT_REJECTED and "two servos with id 2" in err and len(err.strip().splitlines()) == 1 and writes == []
    away = {**at_home(), 2: 2048}
    with make_emulator("feetech", ids=(1, 2, 3), positions=away) as emu:
        rc, _ = play(tmp_path, "feetech", emu)
        writes = [ev for ev in emu.events if ev.kind in ("sync_write", "write")]
    err = capsys.readouterr().err
    assert rc == EXIT_OFF_PATH and "not at the plan's first pose" in err and "nothing was written" in err and writes == []


def test_torque_off_on_stop_says_the_arm_is_limp(tmp_path, capsys):
    cal = write_bus_calibration(tmp_path / "cal.toml", "feetech", on_stop="torque_off")
    assert load_calibration(cal).on_stop == "torque_off"
    with make_emulator("feetech", ids=(1, 2, 3), positions=at_home()) as emu:
        _inject_on_goal(emu, 8, "stall")
        argv = ["--calibration", cal, "--arm", ARM, "--reference", "joint", "--reference-steps", "20", "--goal", *GOAL]
        rc = deploy([str(a) for a in (*argv, "--port", emu.port, "--log", tmp_path / "p.log", "--settle", "0.3")])
        torque = [s.torque for s in emu.servos.values()]
    assert rc == EXIT_OFF_PATH and "torque off: the arm is limp" in capsys.readouterr().err
    assert not any(torque)


def test_dry_run_prints_the_sync_writes_and_opens_no_port(tmp_path, capsys):
    cal = write_bus_calibration(tmp_path / "cal.toml", "dynamixel")
    argv = [
        "--calibration",
        cal,
        "--arm",
        ARM,
        "--reference",
        "joint",
        "--goal",
        *GOAL,
        "--dry-run",
        "--port",
        "/dev/nonexistent",
    ]
    assert deploy([str(a) for a in argv]) == EXIT_OK
    out = capsys.readouterr().out
    periods = [line for line in out.splitlines() if line.strip().endswith("'") and " s " in line]
    assert len(periods) > 10 and all("ff ff fd 00 fe" in line for line in periods)  # a Protocol 2.0 sync write each


@pytest.mark.parametrize(
    "arm, goal",
    [("so101", ("0.30", "0.05", "0.20")), ("open_manipulator_x", ("0.22", "0.05", "0.15"))],
)
def test_the_real_arm_files_play_on_their_emulated_servos_with_the_tool_level(tmp_path, arm, goal, capsys):
    """The example calibrations on emulators started from them (``emulator --calibration --arm``):
    four servos, the wrist's following the level rule; the tool's measured pitch stays within 0.5°."""
    from assistive_arm_gym.commands.emulator import EmulatorConfig

    cal, arm_file = ROOT / "examples" / "arms" / f"{arm}.calibration.toml", ROOT / "examples" / "arms" / f"{arm}.toml"
    cfg = EmulatorConfig(calibration=str(cal), arm=str(arm_file))
    with make_emulator(cfg.board_name, **cfg.emulator_options()) as emu:
        argv = ["--calibration", cal, "--arm", arm_file, "--reference", "joint", "--goal", *goal, "--settle", "0.2"]
        rc = deploy([str(a) for a in (*argv, "--port", emu.port, "--log", tmp_path / "p.log")])
    assert rc == EXIT_OK, capsys.readouterr().err
    rows = [r for r in read_trace(tmp_path / "p.measured.csv") if r["segment"] in ("trajectory", "goal")]
    spec = ArmSpec.from_file(arm_file)
    assert spec.wrist is not None and spec.wrist.level
    j2, j3, w = spec.joints[1], spec.joints[2], spec.wrist
    # the tool's elevation in the arm's plane: the sum of the pitch joints' angles and offsets
    pitch = np.array([float(r["q2"]) + j2.offset + float(r["q3"]) + j3.offset + float(r["q4"]) + w.offset for r in rows])
    moved = np.ptp([float(r["q2"]) for r in rows])
    assert moved > 0.1 and np.rad2deg(np.ptp(pitch)) < 0.5, (moved, np.rad2deg(np.ptp(pitch)))


@pytest.mark.parametrize(
    "arm, goal",
    [("so101", ("0.30", "0.05", "0.20")), ("open_manipulator_x", ("0.22", "0.05", "0.15"))],
)
def test_a_gentle_preset_pick_plays_closed_loop_on_the_emulated_arm(tmp_path, arm, goal, capsys):
    """The whole way: train the gentle preset for the arm file (quick), pick the glass-of-water
    controller, roll it out and play it on the emulated servos, the measured path inside tolerance."""
    from assistive_arm_gym.commands.emulator import EmulatorConfig
    from assistive_arm_gym.commands.select import main as select
    from assistive_arm_gym.commands.train import main as train

    cal, arm_file = ROOT / "examples" / "arms" / f"{arm}.calibration.toml", ROOT / "examples" / "arms" / f"{arm}.toml"
    run, glass = tmp_path / "run", tmp_path / "glass.safetensors"
    quick = ["--quick", "--no-figures", "--no-progress"]
    assert train(["--preset", "gentle", "--arm", str(arm_file), *quick, "--out", str(run)]) == 0
    assert select([str(run), "--profile", "glass_of_water", "--out", str(glass)]) == 0
    cfg = EmulatorConfig(calibration=str(cal), arm=str(arm_file))
    with make_emulator(cfg.board_name, **cfg.emulator_options()) as emu:
        argv = ["--calibration", cal, "--arm", arm_file, "--controller", glass, "--goal", *goal, "--settle", "0.2"]
        rc = deploy([str(a) for a in (*argv, "--port", emu.port, "--log", tmp_path / "p.log")])
    out = capsys.readouterr()
    assert rc == EXIT_OK, out.err
    assert "reached the goal" in out.out and "every joint within its tolerances" in out.out
    rows = read_trace(tmp_path / "p.measured.csv")
    played = [r for r in rows if r["segment"] == "trajectory"]
    assert len(played) > 20


@pytest.fixture(scope="module")
def so101_glass(tmp_path_factory):
    """A quick gentle-preset run for the SO-101 and its glass-of-water pick, as a controller file."""
    from assistive_arm_gym.commands.select import main as select
    from assistive_arm_gym.commands.train import main as train

    d = tmp_path_factory.mktemp("so101")
    arm = ROOT / "examples" / "arms" / "so101.toml"
    quick = ["--quick", "--no-figures", "--no-progress"]
    assert train(["--preset", "gentle", "--arm", str(arm), *quick, "--out", str(d / "run")]) == 0
    assert select([str(d / "run"), "--profile", "glass_of_water", "--out", str(d / "glass.safetensors")]) == 0
    return d / "glass.safetensors"


@pytest.mark.parametrize("fault", [None, "stall"])
def test_live_control_reaches_the_goal_and_stops_on_a_stall(tmp_path, so101_glass, fault, capsys):
    from assistive_arm_gym.commands.emulator import EmulatorConfig

    cal, arm = ROOT / "examples" / "arms" / "so101.calibration.toml", ROOT / "examples" / "arms" / "so101.toml"
    cfg = EmulatorConfig(calibration=str(cal), arm=str(arm))
    with make_emulator(cfg.board_name, **cfg.emulator_options()) as emu:
        if fault:
            _inject_on_goal(emu, 15, fault)  # mid-motion: the live steps are 50 ms apart
        argv = ["--calibration", cal, "--arm", arm, "--controller", so101_glass, "--goal", "0.30", "0.05", "0.20", "--live"]
        rc = deploy([str(a) for a in (*argv, "--port", emu.port, "--log", tmp_path / "p.log")])
    out = capsys.readouterr()
    rows = read_trace(tmp_path / "p.measured.csv")
    live = [r for r in rows if r["segment"] == "live"]
    assert len(live) > 10 and "live: paper observations from the measured angles" in out.out
    if fault is None:
        assert rc == EXIT_OK, out.err
        spec = ArmSpec.from_file(arm)
        from assistive_arm_gym.sim.arm import forward_kinematics

        last = np.array([float(rows[-1][f"q{i}"]) for i in (1, 2, 3)])
        assert np.linalg.norm(forward_kinematics(last, spec) - np.array([0.30, 0.05, 0.20])) < 0.015  # measured hand at the goal
    else:
        assert rc == EXIT_OFF_PATH and "servo 2" in out.err and "rated load" in out.err, out.err
        assert int(live[-1]["step"]) <= 15 + 2
