"""Task profiles: the built-in ones, user files, picking from a front, and the select command."""

from __future__ import annotations

import json

import numpy as np
import pytest

from assistive_arm_gym.commands.select import main
from assistive_arm_gym.evaluation.profiles import PROFILES, load_profiles, profile_weights, select_index, validated_pick
from assistive_arm_gym.loading.run import select_controller
from assistive_arm_gym.rundir.contents import read_front
from assistive_arm_gym.sim.objectives import OBJECTIVE_SCALES, scalar_weights

# fast / straight / smooth, and a compromise
FRONT = np.array([[10.0, 0.30, 3.0], [60.0, 0.01, 2.0], [80.0, 0.20, 0.5], [30.0, 0.08, 1.2]])


def test_each_profile_picks_what_it_says():
    picks = {name: select_index(FRONT, prof) for name, prof in PROFILES.items()}
    assert picks == {"empty_bottle": 0, "shortest_path": 1, "glass_of_water": 2, "balanced": 3}
    assert select_index(FRONT[:1], PROFILES["balanced"]) == 0
    with pytest.raises(ValueError, match="non-empty"):
        select_index(np.zeros((0, 3)), PROFILES["balanced"])


def test_user_profiles_are_checked(tmp_path):
    path = tmp_path / "mine.json"
    path.write_text(json.dumps({"spill_nothing": {"method": "asf", "weights": [0, 0, 1]}}))
    assert load_profiles(path)["spill_nothing"]["weights"] == [0, 0, 1] and "balanced" in load_profiles(path)
    for bad, message in [
        ({"x": {"method": "knn", "weights": [1, 1, 1]}}, "'method'"),
        ({"x": {"method": "asf", "weights": [1, -1, 1]}}, "'weights'"),
        ([1, 2], "JSON object"),
    ]:
        path.write_text(json.dumps(bad))
        with pytest.raises(ValueError, match=message):
            load_profiles(path)
    path.write_text("{not json")
    with pytest.raises(ValueError, match="not a readable JSON profiles file"):
        load_profiles(path)


def test_weights():
    np.testing.assert_allclose(scalar_weights([1, 1, 1]), 1 / OBJECTIVE_SCALES)
    np.testing.assert_allclose(profile_weights("glass_of_water"), PROFILES["glass_of_water"]["weights"])
    for bad in ([0, 0, 0], [1, np.nan, 1], [1, 1]):
        with pytest.raises(ValueError, match="weights"):
            scalar_weights(bad)
    with pytest.raises(ValueError, match="unknown task profile 'full_bucket'"):
        profile_weights("full_bucket")


def test_profiles_order_their_picks(quick_moea_run):
    sel = json.loads((quick_moea_run / "selected.json").read_text())
    g, b, e = sel["glass_of_water"], sel["balanced"], sel["empty_bottle"]
    assert g["f_stability"] <= b["f_stability"] <= e["f_stability"]
    assert e["f_time"] <= b["f_time"] <= g["f_time"]


def test_validated_pick_keeps_members_that_validate_and_says_when_none_does():
    validation = np.array([0.99, 0.60, 0.97, 0.96])  # FRONT's second row (the straightest) generalises badly
    for name, prof in PROFILES.items():
        j, ok = validated_pick(FRONT, validation, prof, floor=0.95)
        keep = [0, 2, 3]
        assert ok and j == keep[select_index(FRONT[keep], prof)], name
        assert validation[j] >= 0.95
    straight = PROFILES["shortest_path"]
    assert validated_pick(FRONT, validation, straight, 0.0) == (select_index(FRONT, straight), True)
    # no member reaches the floor: the pick among the best-validating ones, flagged
    assert validated_pick(FRONT, validation, PROFILES["balanced"], 0.995) == (0, False)
    tie = np.array([0.9, 0.9, 0.5, 0.9])
    j, ok = validated_pick(FRONT, tie, PROFILES["glass_of_water"], 0.95)
    assert not ok and j in (0, 1, 3) and j == [0, 1, 3][select_index(FRONT[[0, 1, 3]], PROFILES["glass_of_water"])]
    with pytest.raises(ValueError, match="one validation success per front member"):
        validated_pick(FRONT, validation[:2], PROFILES["balanced"], 0.9)
    with pytest.raises(ValueError, match=r"in \[0, 1\]"):
        validated_pick(FRONT, validation, PROFILES["balanced"], 95)


def test_select_controller_and_its_command(quick_moea_run, tmp_path, capsys):
    sel = json.loads((quick_moea_run / "selected.json").read_text())
    for name in PROFILES:
        picked = select_controller(quick_moea_run, name)
        assert picked["id"] == sel[name]["id"] and picked["validated"] == sel[name]["validated"]
        assert isinstance(picked["f_time"], float) and isinstance(picked["validation_success"], float | int)
    # a floor of 0 picks on the whole front, as the profile alone would
    front = read_front(quick_moea_run)
    whole = select_controller(quick_moea_run, "balanced", min_validation_success=0.0)
    assert whole["id"] == front.ids[select_index(front.F, PROFILES["balanced"])] and whole["validated"] is True
    assert main([str(quick_moea_run), "--profile", "glass_of_water", "--out", str(tmp_path / "glass")]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["written"] == str(tmp_path / "glass.safetensors") and (tmp_path / "glass.safetensors").is_file()
    assert main([str(quick_moea_run), "--profile", "nope"]) == 2
    assert "unknown profile 'nope'" in capsys.readouterr().err
    assert main([str(tmp_path)]) == 2 and "no front.csv" in capsys.readouterr().err
