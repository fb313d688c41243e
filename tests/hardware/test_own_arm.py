"""Your arm: the example arms trained (--quick), a controller played on the SSC-32 emulator with the
arm's own calibration, and refused on an arm it was not trained for."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest

from assistive_arm_gym import ArmSpec
from assistive_arm_gym.commands.train import main as train_main
from tests.hardware.helpers import FAST, ROOT, decode_ssc32, make_emulator, run_cli

ARMS = ROOT / "examples" / "arms"


@pytest.mark.parametrize("name", ["desktop", "large"])
def test_an_example_arm_is_trained_then_played_with_its_own_calibration(tmp_path, capsys, name):
    pytest.importorskip("torch")
    from assistive_arm_gym.evaluation.evaluator import evaluate_policies
    from assistive_arm_gym.policies.controller import load_controller
    from assistive_arm_gym.rundir.contents import read_tasks

    arm, cal = ARMS / f"{name}.toml", ARMS / f"{name}.calibration.toml"
    spec = ArmSpec.from_file(arm)
    run = tmp_path / name
    assert train_main(["--quick", "--arm", str(arm), "--out", str(run), "--no-progress", "--no-figures"]) == 0
    config = json.loads((run / "config.json").read_text())
    assert ArmSpec.from_dict(config["spec"]) == spec and config["config"]["arm"] == str(arm)
    assert config["hv_normalisation"]["scale"][1] == pytest.approx(spec.reach / 0.54)
    pick = json.loads((run / "selected.json").read_text())["balanced"]["id"]
    path = run / "controllers" / f"{pick}.safetensors"
    net = load_controller(path)
    assert net.spec == spec  # the arm is in every controller file
    # a training task the pick reaches (a --quick search reaches some): played through the emulator
    train, held = read_tasks(run)
    tasks = train + held
    ev = evaluate_policies([net], tasks, spec)
    task = tasks[int(np.flatnonzero(ev.success[0])[0])]
    argv = ["--calibration", cal, "--arm", arm, "--controller", path, "--goal", *task.goal, "--start-q", *task.start_q]
    with make_emulator("ssc32") as emu:
        rc = run_cli([*argv, "--port", emu.port, *FAST])
        raw, _ = emu.snapshot()
    out = capsys.readouterr()
    assert rc == 0, out.err
    moves, _, _ = decode_ssc32(raw)
    joints = tomllib.loads(cal.read_text())["joints"]
    # the last pose sent is the rollout's last pose, through this arm's calibration
    from assistive_arm_gym.evaluation.evaluator import rollout

    _, q, _ = rollout(net, task, spec)
    for i, jn in enumerate(("shoulder", "upper_arm", "lower_arm")):
        j = joints[jn]
        want = j["zero_us"] + (-1 if j["invert"] else 1) * j["us_per_rad"] * q[-1, i]
        assert abs(moves[-1][j["channel"]] - want) <= 0.5 + 1e-9
    # the same controller on the paper's arm (no --arm) or on another arm file: refused, naming both, nothing sent
    other = ARMS / ("large.toml" if name == "desktop" else "desktop.toml")
    for extra, theirs in (([], "paper"), (["--arm", other], other.stem)):
        base = [a for a in argv if a not in ("--arm", arm)]
        with make_emulator("ssc32") as emu:
            rc = run_cli([*base, *extra, "--port", emu.port, *FAST])
            raw, _ = emu.snapshot()
        err = capsys.readouterr().err
        assert rc == 2 and raw == b"", err
        assert f"trained for another arm than deploy was given: arm '{name}' vs arm '{theirs}'" in err


def test_the_gui_refuses_a_missing_run_or_a_run_of_another_arm(tmp_path, moea_run):
    from assistive_arm_gym.gui import check_gui_run
    from assistive_arm_gym.rundir.files import RunError

    with pytest.raises(RunError, match="no such run directory"):
        check_gui_run(str(tmp_path / "nowhere"), ArmSpec())
    check_gui_run(str(moea_run), ArmSpec())  # the paper's run on the paper's arm
    with pytest.raises(ValueError, match="trained for another arm than the GUI was given: arm 'paper' vs arm 'desktop'"):
        check_gui_run(str(moea_run), ArmSpec.from_file(ARMS / "desktop.toml"))
