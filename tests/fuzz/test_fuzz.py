"""Hostile input, generated: every reader either gives a valid result or a clear error
(``ValueError`` or its subclasses, exit 2 for the CLI), never a traceback; deploy never sends a
byte when it refuses."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import assistive_arm_gym  # noqa: F401  (registers the env)
from assistive_arm_gym.hardware.calibration import Calibration, CalibrationError, load_calibration
from assistive_arm_gym.hardware.trajectory import Trajectory, TrajectoryError, read_trajectory_csv
from tests.hardware.helpers import FAST, make_emulator, run_cli
from tests.helpers import ROOT

EXAMPLE = (ROOT / "deploy" / "calibration.example.toml").read_text()
FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

values = st.one_of(
    st.integers(-(10**30), 10**30).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),  # TOML spells them inf / nan too
    st.sampled_from(['"ssc32"', '"maestro"', '"x"', "true", "false", "[]", "{}", '"\ufeff"', "", "=", "[joints.elbow]"]),
    st.text(max_size=8).map(lambda s: '"' + s.replace("\\", "").replace('"', "") + '"'),
)


@st.composite
def mutated_calibration(draw) -> str:
    """The example calibration with lines dropped, values replaced and junk inserted."""
    lines = EXAMPLE.splitlines()
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(lines) - 1))
        action = draw(st.sampled_from(["drop", "value", "junk", "dup"]))
        if action == "drop":
            lines.pop(i)
        elif action == "value" and "=" in lines[i]:
            key = lines[i].split("=", 1)[0]
            lines[i] = f"{key}= {draw(values)}"
        elif action == "junk":
            lines.insert(i, draw(st.text(max_size=20)))
        else:
            lines.insert(i, lines[i])
        if not lines:
            break
    return "\n".join(lines)


@FUZZ
@given(text=mutated_calibration())
def test_calibration_reader_never_tracebacks(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("cal") / "cal.toml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        cal = load_calibration(path)
    except CalibrationError as exc:
        assert str(exc) and len(str(exc)) < 2000
    else:
        assert isinstance(cal, Calibration)


cells = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64).map(repr),
    st.floats(-3.0, 3.0).map(lambda x: f"{x:.4f}"),
    st.sampled_from(["", "t", "q1", "1e400", "-0", "0x10", " 1 ", "\ufeff0", "nan", "1,2"]),
)


@st.composite
def csv_text(draw) -> str:
    header = draw(st.sampled_from(["t,q1,q2,q3", "\ufefft,q1,q2,q3", "t,q1,q2", "q1,q2,q3,t", "", "t;q1;q2;q3"]))
    rows = draw(st.lists(st.lists(cells, min_size=0, max_size=5), max_size=12))
    if draw(st.booleans()):  # mostly well-formed rows: increasing t, angles near home
        n = draw(st.integers(2, 12))
        t = np.cumsum([0.0] + [draw(st.floats(-0.01, 0.2)) for _ in range(n - 1)])
        rows = [[repr(float(ti)), *(f"{draw(st.floats(-3, 3)):.3f}" for _ in range(3))] for ti in t]
    return "\n".join([header, *(",".join(r) for r in rows)])


@FUZZ
@given(text=csv_text())
def test_trajectory_reader_never_tracebacks(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("csv") / "m.csv"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        traj = read_trajectory_csv(path)
    except TrajectoryError as exc:
        assert str(exc)
    else:
        assert isinstance(traj, Trajectory) and np.all(np.isfinite(traj.q)) and np.all(np.diff(traj.t) > 0)


option_values = st.one_of(
    st.none(),
    st.sampled_from(["P1", "P2", "P3", "", 0, 1.5, math.nan]),
    st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-0.6, 0.6)), max_size=4),
    st.lists(st.text(max_size=2), max_size=3),
)


@FUZZ
@given(options=st.dictionaries(st.sampled_from(["task", "start", "goal", "start_q", "speed", "seed"]), option_values, max_size=3))
def test_reset_options_give_a_valid_start_or_a_value_error(options):
    env = gym.make("AssistiveArmReach-v0", obs_mode="joints")
    try:
        obs, info = env.reset(seed=0, options=options)
    except ValueError as exc:
        assert str(exc)
    else:
        assert env.observation_space.contains(obs) and np.isfinite(info["distance"])
        env.step(env.action_space.sample())
    finally:
        env.close()


@pytest.fixture(scope="module")
def emulator():
    with make_emulator("ssc32") as emu:
        yield emu


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=csv_text())
def test_deploy_sends_nothing_when_it_refuses(tmp_path_factory, emulator, text):
    d: Path = tmp_path_factory.mktemp("deploy")
    (d / "cal.toml").write_text(EXAMPLE)
    (d / "m.csv").write_text(text, encoding="utf-8", errors="surrogatepass")
    before, _ = emulator.snapshot()
    rc = run_cli(
        ["--calibration", d / "cal.toml", "--trajectory", d / "m.csv", "--port", emulator.port, "--log", d / "x.log", *FAST]
    )
    after, _ = emulator.snapshot()
    assert rc in (0, 2, 3)
    if rc == 2:
        assert after == before  # refused: not a byte
