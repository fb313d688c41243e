"""``assistive-arm``: the dispatcher, every command's help, and the entry point from a wheel."""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import venv
from pathlib import Path

import pytest

from assistive_arm_gym.commands import COMMANDS, main
from tests.helpers import ROOT


def test_usage_and_unknown_commands(capsys):
    assert main([]) == 2 and "commands:" in capsys.readouterr().out
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert f"  {name}" in out
    assert main(["trian"]) == 2 and "unknown command 'trian'" in capsys.readouterr().err


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_command_has_help(name, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")
    with pytest.raises(SystemExit) as exc:
        main([name, "--help"])
    assert exc.value.code == 0
    assert "--" in capsys.readouterr().out  # tyro printed the options


def _help(name, capsys, monkeypatch) -> str:
    monkeypatch.setenv("COLUMNS", "200")
    with pytest.raises(SystemExit):
        main([name, "--help"])
    return capsys.readouterr().out


def test_help_placeholders_and_defaults(capsys, monkeypatch):
    assert "MOEA_RUN RL_RUN" in _help("compare", capsys, monkeypatch)
    assert "[OPTIONS] RUN" in _help("select", capsys, monkeypatch)
    report = _help("report", capsys, monkeypatch)
    assert "--controller FILE" in report and "(default: )" not in report
    train = _help("train", capsys, monkeypatch)
    assert "(default: )" not in train and "(default: every island all three)" in train
    gui = _help("gui", capsys, monkeypatch)
    assert "--token, --no-token" in gui and "--no-no-token" not in gui
    assert "a run trained for another arm is refused" in gui  # one docstring, no hard line break


def test_help_never_breaks_a_docstring_mid_sentence(capsys, monkeypatch):
    # docstrings wrapped in the source, continued by a line starting with "(" or indented in the class body
    deploy = _help("deploy", capsys, monkeypatch)
    assert "every motion is checked against it (default: the paper's arm)" in deploy
    assert "in joint space or along the straight line" in deploy
    assert "(the approach from home, the motion, the way back)" in deploy


def test_sweep_names_the_flag_it_does_not_know(capsys):
    assert main(["sweep", "--seds", "1"]) == 2
    err = capsys.readouterr().err
    assert err == "error: unrecognized option --seds (did you mean --seeds?)\n"


@pytest.mark.parametrize(
    ("args", "line"),
    [
        (["--goal", "1", "2"], "--goal takes 3 numbers X Y Z in metres (got 2)"),
        (["--goal", "0.1", "0.2", "-0.3", "--start-q", "0", "-1"], "--start-q takes 3 numbers Q1 Q2 Q3 in rad (got 2)"),
    ],
)
def test_deploy_says_how_many_numbers_a_triple_takes(args, line, capsys):
    argv = ["deploy", "--calibration", str(ROOT / "deploy" / "calibration.example.toml"), "--controller", "x", *args]
    assert main(argv) == 2
    assert capsys.readouterr().err == f"assistive-arm deploy: {line}\n"  # one line, before anything is loaded


def test_deploy_and_emulator_start_without_torch():
    code = (
        "import sys; from assistive_arm_gym import commands; import importlib;"
        "[importlib.import_module('assistive_arm_gym.commands.' + commands.COMMANDS[c][0]) for c in ('deploy', 'emulator')];"
        "print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "False"


def test_entry_point_from_a_wheel(tmp_path):
    """Build the wheel, install it (no editable link to this checkout) and run the main job's
    entry point from a directory that is not the repository."""
    # setuptools builds in the source tree (build/, *.egg-info), so build from a copy of what the wheel needs
    src = tmp_path / "src"
    shutil.copytree(ROOT / "assistive_arm_gym", src / "assistive_arm_gym", ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(ROOT / name, src / name)
    wheels = tmp_path / "wheels"
    built = subprocess.run(
        [sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(wheels), str(src)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert built.returncode == 0, built.stderr
    assert "deprecat" not in (built.stdout + built.stderr).lower(), built.stdout + built.stderr
    (wheel,) = wheels.glob("assistive_arm_gym-*.whl")
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(system_site_packages=True, with_pip=False).create(env_dir)
    python = env_dir / "bin" / "python"
    # the new venv sees the base interpreter's packages; when this test runs inside a venv (the README's
    # way), the dependencies are in this interpreter's site-packages instead: a .pth puts them on its path
    (inner,) = (env_dir / "lib").glob("python3*/site-packages")
    (inner / "outer_site_packages.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    # this interpreter's pip installs into the venv (pip >= 22.3), which has no pip of its own
    subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "-q", str(wheel)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    where = subprocess.run(
        [str(python), "-c", "import assistive_arm_gym; print(assistive_arm_gym.__file__)"],
        capture_output=True,
        text=True,
        check=True,
        cwd=work,
        env=env,
    )
    assert Path(where.stdout.strip()).is_relative_to(env_dir), where.stdout  # the wheel, not this checkout
    proc = subprocess.run(
        [str(env_dir / "bin" / "assistive-arm"), "train", "--quick", "--no-figures", "--no-progress", "--out", "run"],
        capture_output=True,
        text=True,
        cwd=work,
        env=env,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert (work / "run" / "front.csv").is_file() and (work / "run" / "summary.md").is_file()
    # the scene preset's table ships in the wheel (package data), not only in a checkout
    quick_scene = ["--generations", "2", "--heldout-tasks", "4", "--validation-tasks", "4"]
    scene = subprocess.run(
        [
            str(env_dir / "bin" / "assistive-arm"),
            "train",
            "--preset",
            "scene",
            "--quick",
            *quick_scene,
            "--no-figures",
            "--no-progress",
            "--out",
            "scene",
        ],
        capture_output=True,
        text=True,
        cwd=work,
        env=env,
        timeout=300,
    )
    assert scene.returncode == 0, scene.stderr
    config = json.loads((work / "scene" / "config.json").read_text())
    assert Path(config["config"]["scene"]).is_relative_to(env_dir), config["config"]["scene"]
    assert (work / "scene" / "front.csv").is_file()
