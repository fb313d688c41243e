"""Hostile files and sizes, generated: arm files, URDFs, scenes, run directories (as the GUI loads them),
names, the urdf and train commands' arguments, the vector env's sizes. Each case is a valid result or
one line naming the file or the field (``ValueError``, exit 2), within its 2 s deadline, with its input
unchanged; a refused deploy sends nothing."""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import xml.etree.ElementTree as ET
from datetime import timedelta
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from assistive_arm_gym.sim.arm import DT_RANGE, LIMIT_RAD, MAX_LINK_M, ArmSpec
from assistive_arm_gym.sim.scene import Scene
from assistive_arm_gym.util.strict import NAME, strict_float
from tests.helpers import ROOT

ARMS = ROOT / "assistive_arm_gym" / "examples" / "arms"
SCENES = ROOT / "assistive_arm_gym" / "examples" / "scenes"
DEADLINE = timedelta(seconds=2)  # the per-case time limit: a hang or a slow refusal fails the case


def fuzz(n: int):
    return settings(
        max_examples=n,
        deadline=DEADLINE,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )


# What a hostile user types where a value goes, as TOML: big and tiny numbers, non-numbers, strings a
# name must not hold (a quote, '<', a control character, a line separator), wrong types.
TOML_VALUES = st.one_of(
    st.sampled_from(
        [
            "1" + "0" * 400,
            "-" + "9" * 25,
            "1e308",
            "-1e308",
            "nan",
            "inf",
            "-inf",
            "0",
            "-0.0",
            "1e-12",
            "true",
            "[]",
            "{}",
            "[1e308, 1e308]",
            "[-7.0, 7.0]",
            "[0.0, 0.0]",
            "[[[[1]]]]",
            '"x"',
            '"a\\"b"',
            '"a<b&c"',
            '"\\u0007"',
            '"\\u2028"',
            '" "',
            '""',
            '"../../etc"',
            '"' + "n" * 200 + '"',
        ]
    ),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.integers(-(2**70), 2**70).map(str),
)


def mutate_toml(draw, text: str) -> str:
    """``text`` with one to three ``key = value`` lines given a hostile value (or dropped, or doubled)."""
    lines = text.splitlines()
    keyed = [i for i, ln in enumerate(lines) if "=" in ln and not ln.lstrip().startswith("#")]
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.sampled_from(keyed))
        key = lines[i].split("=", 1)[0]
        action = draw(st.sampled_from(["value", "value", "value", "drop", "dup"]))
        if action == "value":
            lines[i] = f"{key}= {draw(TOML_VALUES)}"
        elif action == "drop":
            lines[i] = ""
        else:
            lines.insert(i, lines[i])
            keyed = [j + (j >= i) for j in keyed]
    return "\n".join(lines) + "\n"


def _one_line(exc: BaseException, path: Path | None = None) -> str:
    text = str(exc)
    assert text and "\n" not in text and len(text) < 800, text
    if path is not None:
        assert str(path) in text, text
    return text


def _check_arm(spec: ArmSpec) -> None:
    """What every accepted arm satisfies: physical ranges, a safe name, a URDF that is XML and reads back."""
    assert NAME.fullmatch(spec.name) and all(j.name == "" or NAME.fullmatch(j.name) for j in spec.joints)
    assert DT_RANGE[0] <= spec.dt <= DT_RANGE[1] and np.all(np.abs(spec.qlim) <= LIMIT_RAD)
    assert all(max(abs(j.a), abs(j.d)) <= MAX_LINK_M for j in spec.joints)
    ET.fromstring(spec.to_urdf())


ARM_TEXTS = {p.name: p.read_text() for p in sorted(ARMS.glob("*.toml")) if "calibration" not in p.name}


@fuzz(120)
@given(data=st.data(), base=st.sampled_from(sorted(ARM_TEXTS)))
def test_a_generated_arm_file_is_an_arm_or_one_line(tmp_path_factory, data, base):
    path = tmp_path_factory.mktemp("arm") / "arm.toml"
    path.write_text(mutate_toml(data.draw, ARM_TEXTS[base]), encoding="utf-8")
    try:
        spec = ArmSpec.from_file(path)
    except ValueError as exc:
        event("refused")
        _one_line(exc, path)
        return
    event("accepted")
    _check_arm(spec)
    again = path.with_name("again.toml")
    spec.to_file(again)
    assert ArmSpec.from_file(again) == spec


SCENE_TEXTS = {p.name: p.read_text() for p in sorted(SCENES.glob("*.toml"))}


@fuzz(60)
@given(data=st.data(), base=st.sampled_from(sorted(SCENE_TEXTS)))
def test_a_generated_scene_file_is_a_scene_or_one_line(tmp_path_factory, data, base):
    path = tmp_path_factory.mktemp("scene") / "scene.toml"
    path.write_text(mutate_toml(data.draw, SCENE_TEXTS[base]), encoding="utf-8")
    try:
        scene = Scene.from_file(path)
    except ValueError as exc:
        _one_line(exc, path)
        return
    assert NAME.fullmatch(scene.name) and all(NAME.fullmatch(b.name) for b in scene.boxes)


# ---- URDF: attributes replaced by what a hostile file holds (XML-escaped, so the file is well formed)
URDF_VALUES = st.one_of(
    st.sampled_from(
        ["", "nan", "inf", "1e400", "1_0", "0x10", "1 2", "1 2 3 4", "1e308 1e308 1e308", 'a"b', "a<b", "\x07", "l1", "base_link"]
    ),
    st.text(max_size=12),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=1, max_size=4).map(lambda v: " ".join(map(repr, v))),
)
URDF_TEXT = ArmSpec.from_file(ARMS / "so101.toml").to_urdf()


@fuzz(80)
@given(data=st.data())
def test_a_generated_urdf_is_an_arm_or_one_line(tmp_path_factory, data):
    root = ET.fromstring(URDF_TEXT)
    elements = [el for el in root.iter() if el.attrib]
    for _ in range(data.draw(st.integers(1, 3))):
        el = data.draw(st.sampled_from(elements))
        key = data.draw(st.sampled_from(sorted(el.attrib)))
        el.set(key, data.draw(URDF_VALUES).replace("\x00", ""))
    path = tmp_path_factory.mktemp("urdf") / "arm.urdf"
    path.write_bytes(ET.tostring(root, encoding="utf-8"))
    try:
        spec = ArmSpec.from_urdf(path)
    except ValueError as exc:
        event("refused")
        _one_line(exc, path)
        return
    event("accepted")
    _check_arm(spec)


@fuzz(80)
@given(name=st.one_of(st.text(max_size=70), st.from_regex(NAME, fullmatch=True)))
def test_a_name_is_refused_or_written_into_urdf_and_toml_as_it_is(tmp_path_factory, name):
    from dataclasses import replace

    try:
        spec = replace(ArmSpec(), name=name)
    except ValueError as exc:
        assert not NAME.fullmatch(name)
        _one_line(exc)
        return
    assert NAME.fullmatch(name)
    assert ET.fromstring(spec.to_urdf()).get("name") == name
    path = tmp_path_factory.mktemp("name") / "arm.toml"
    spec.to_file(path)
    assert ArmSpec.from_file(path).name == name


# ---- run directories, as the GUI loads them -------------------------------------------------------
ID_VALUES = st.sampled_from(["../../x", "../c0000", "/etc/passwd", "a/b", "", ".hidden", "c 1", "c\x07", "é", "x" * 100, "c0000"])
CELL_VALUES = st.one_of(
    st.sampled_from(["nan", "NaN", "inf", "-inf", "1_0", "", " ", "1e400", "0x10", "1,5", "--1", "١", "1e5"]),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
)


def _strict(cell: str) -> bool:
    try:
        strict_float(cell)
    except ValueError:
        return False
    return True


@pytest.fixture(scope="module")
def gui_run(quick_moea_run, tmp_path_factory) -> Path:
    pytest.importorskip("viser", reason="the [gui] extra is not installed")
    run = tmp_path_factory.mktemp("gui_run") / "run"
    shutil.copytree(quick_moea_run, run)
    return run


@fuzz(80)
@given(data=st.data())
def test_a_generated_front_csv_is_loaded_whole_or_refused_in_one_line(gui_run, data):
    import csv

    from assistive_arm_gym.gui.app import check_gui_run

    original = (gui_run / "front.csv").read_text()
    rows = list(csv.DictReader(io.StringIO(original)))
    for _ in range(data.draw(st.integers(1, 3))):
        r = data.draw(st.sampled_from(rows))
        column = data.draw(st.sampled_from(["id", "f_time", "f_distance", "f_stability"]))
        r[column] = data.draw(ID_VALUES if column == "id" else CELL_VALUES)
    if data.draw(st.booleans()):
        rows.append(dict(rows[0]))  # an id twice
    ids = [r["id"] for r in rows]
    hostile_id = len(set(ids)) < len(ids) or not all(NAME.fullmatch(i) for i in ids)
    hostile_cell = not all(_strict(r[k]) for r in rows for k in ("f_time", "f_distance", "f_stability"))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    try:
        (gui_run / "front.csv").write_text(buf.getvalue())
        try:
            run = check_gui_run(str(gui_run), ArmSpec())
        except ValueError as exc:
            event("refused")
            _one_line(exc)
            assert "front.csv" in str(exc) or "controllers" in str(exc)
            return
        event("loaded")
        assert not hostile_id and not hostile_cell, "a hostile id or number was loaded"
        assert all(NAME.fullmatch(i) for i in run.front.ids) and np.all(np.isfinite(run.front.F))
    finally:
        (gui_run / "front.csv").write_text(original)


def test_a_million_row_front_csv_is_refused_at_its_ceiling_before_it_is_held(gui_run):
    from assistive_arm_gym.gui.app import check_gui_run
    from assistive_arm_gym.util.limits import MAX_POPULATION

    run = gui_run.parent / "million"
    shutil.copytree(gui_run, run)
    with (run / "front.csv").open("w") as f:
        f.write("id,f_time,f_distance,f_stability\n")
        f.writelines(f"c{i},1,0.1,1\n" for i in range(1_000_000))
    with pytest.raises(ValueError) as exc:
        check_gui_run(str(run), ArmSpec())
    assert f"more than {MAX_POPULATION:,} rows" in _one_line(exc.value)


# ---- the urdf command: generated arm files, and outputs that are its input ------------------------
@fuzz(60)
@given(
    data=st.data(), base=st.sampled_from(sorted(ARM_TEXTS)), alias=st.sampled_from(["none", "same", "dot", "symlink", "hardlink"])
)
def test_the_urdf_command_exits_0_or_2_in_one_line_and_never_changes_its_input(tmp_path_factory, data, base, alias):
    from assistive_arm_gym.commands.urdf import main as urdf_main

    d = tmp_path_factory.mktemp("urdfcli")
    arm = d / "arm.toml"
    arm.write_text(mutate_toml(data.draw, ARM_TEXTS[base]) if data.draw(st.booleans()) else ARM_TEXTS[base])
    before = arm.read_bytes()
    out = {
        "none": d / "out.urdf",
        "same": arm,
        "dot": d / "." / "arm.toml",
        "symlink": d / "link.toml",
        "hardlink": d / "hard.toml",
    }[alias]
    if alias == "symlink":
        out.symlink_to(arm)
    elif alias == "hardlink":
        os.link(arm, out)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = urdf_main(["--arm", str(arm), "--out", str(out)])
    assert arm.read_bytes() == before
    if alias != "none":
        assert rc == 2
    assert rc in (0, 2)
    if rc == 2:
        assert len(err.getvalue().strip().splitlines()) == 1 and "Traceback" not in err.getvalue(), err.getvalue()
    else:
        ET.fromstring(out.read_text())


# ---- train's sizes: every generated command line holds at least one size past its ceiling; the flag's
# message is tyro's framed one (as for every flag), naming the flag and its bounds
SIZES = {
    "--generations": (1, 100_000),
    "--train-tasks": (1, 100_000),
    "--heldout-tasks": (1, 100_000),
    "--validation-tasks": (1, 100_000),
    "--max-steps": (1, 10_000),
    "--hidden": (1, 4096),
    "--checkpoint-interval": (1, 100_000),
    "--push-popsize": (2, 100_000),
    "--migration-count": (0, 100_000),
}


@fuzz(60)
@given(data=st.data())
def test_a_train_size_past_its_ceiling_is_exit_2_in_one_line_before_anything_is_written(tmp_path_factory, data):
    from assistive_arm_gym.commands.train import main as train_main

    flag = data.draw(st.sampled_from(sorted(SIZES)))
    lo, hi = SIZES[flag]
    bad = data.draw(st.one_of(st.integers(hi + 1, 2**80), st.integers(-(2**80), lo - 1)))
    argv = ["--quick", flag, str(bad), "--no-progress", "--no-figures"]
    if data.draw(st.booleans()):
        argv += ["--islands", *[str(n) for n in data.draw(st.lists(st.integers(100_001, 10**12), min_size=3, max_size=3))]]
    out = tmp_path_factory.mktemp("train") / "run"
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = train_main([*argv, "--out", str(out)])
        except SystemExit as exc:  # tyro exits 2 itself for a flag's error
            rc = exc.code
    text = " ".join(ln.strip("│╭╮╰╯─ ") for ln in err.getvalue().splitlines())  # tyro frames a flag's error
    assert rc == 2 and "Traceback" not in text and "must be a whole number in" in text, err.getvalue()
    assert f"{hi:,}" in text or f"{lo}.." in text or "--islands" in text, text
    assert not out.exists()


# ---- the env's sizes -----------------------------------------------------------------------------
@fuzz(40)
@given(
    num_envs=st.one_of(st.integers(4097, 2**70), st.integers(-(2**70), 0), st.sampled_from([1.5, "4", True, None])),
    steps=st.one_of(st.just(200), st.integers(10_001, 2**70), st.integers(-5, 0)),
)
def test_a_vector_env_size_past_its_ceiling_is_one_value_error_at_once(num_envs, steps):
    import gymnasium as gym

    with pytest.raises(ValueError) as exc:
        gym.make_vec("AssistiveArmReach-v0", num_envs=num_envs, max_episode_steps=steps)
    assert "num_envs" in _one_line(exc.value) or "max_episode_steps" in str(exc.value)


# ---- deploy on a generated arm file: a refusal sends nothing ----------------------------------------
@pytest.fixture(scope="module")
def board():
    from tests.hardware.helpers import make_emulator

    with make_emulator("ssc32") as emu:
        yield emu


@settings(max_examples=30, deadline=timedelta(seconds=10), suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_deploy_on_a_generated_arm_file_sends_nothing_when_it_refuses(tmp_path_factory, board, data):
    from tests.hardware.helpers import FAST, known_motion, run_cli, write_calibration, write_csv

    d = tmp_path_factory.mktemp("deploy_arm")
    arm = d / "arm.toml"
    arm.write_text(mutate_toml(data.draw, ARM_TEXTS["paper.toml"]))
    before_arm = arm.read_bytes()
    cal, motion = write_calibration(d / "cal.toml", "ssc32"), write_csv(d / "m.csv", *known_motion())
    sent_before, _ = board.snapshot()
    rc = run_cli(["--calibration", cal, "--trajectory", motion, "--arm", arm, "--port", board.port, "--log", d / "x.log", *FAST])
    sent_after, _ = board.snapshot()
    assert rc in (0, 2) and arm.read_bytes() == before_arm
    if rc == 2:
        event("refused")
        assert sent_after == sent_before  # not a byte


def test_the_fuzz_suite_generates_at_least_500_cases():
    """The budget the issue asks of the default run: the hypothesis tests of tests/fuzz/ together."""
    import importlib
    import pkgutil

    import tests.fuzz as package

    total = 0
    for info in pkgutil.iter_modules(package.__path__):
        module = importlib.import_module(f"tests.fuzz.{info.name}")
        for name in dir(module):
            fn = getattr(module, name)
            if name.startswith("test_") and hasattr(fn, "hypothesis"):
                total += fn._hypothesis_internal_use_settings.max_examples
    assert total >= 500, total
