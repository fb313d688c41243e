"""The clearance field: its groups and Lipschitz constants, its bound never above the truth (python-fcl the
judge), within its stated width, and its cache (a corrupt or foreign file is rebuilt, never used)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from assistive_arm_gym.sim import field
from assistive_arm_gym.sim.arm import ArmSpec
from assistive_arm_gym.sim.scene import Box, Scene, arm_chain, arm_segments, clearance
from tests.sim.fcl_judge import fcl_box, fcl_capsule, fcl_distance

TABLE = Scene.from_file("examples/scenes/table.toml")
PERSON = Scene.from_file("examples/scenes/seated_person.toml")
ARMS = {"paper": ArmSpec(), "so101 (level wrist)": ArmSpec.from_file("examples/arms/so101.toml")}


def _poses(spec: ArmSpec, n: int, rng: np.random.Generator) -> np.ndarray:
    lim = spec.qlim
    return rng.uniform(lim[:, :1], lim[:, 1:], (3, n))


@pytest.mark.parametrize("name", ARMS)
def test_a_group_moves_only_with_its_joints_and_no_faster_than_its_lipschitz_constants(name):
    spec = ARMS[name]
    rng = np.random.default_rng(0)
    groups = field.chain_groups(spec)
    assert sum(len(parts) for parts, _, _ in groups) == len(arm_chain(np.zeros((3, 1)), spec)[1])  # every part once
    q = _poses(spec, 4000, rng)
    dq = rng.normal(0.0, 0.05, q.shape)
    c0, c1 = field.exact_group_clearance(q, spec, TABLE), field.exact_group_clearance(q + dq, spec, TABLE)
    for g, (_, joints, lip) in enumerate(groups):
        later = q.copy()
        later[joints:] += rng.normal(0.0, 0.5, later[joints:].shape)  # the joints that do not move it
        np.testing.assert_allclose(field.exact_group_clearance(later, spec, TABLE)[g], c0[g], atol=1e-12)
        moved = np.abs(dq[:joints]).T @ lip if joints else np.zeros(q.shape[1])
        assert (np.abs(c1[g] - c0[g]) <= moved + 1e-12).all()
    change = np.abs(c1[-1] - c0[-1]) / np.maximum(np.abs(dq).T @ groups[-1][2], 1e-12)
    assert change.max() > 0.3  # and not a vacuous bound (a level wrist's tool is counted twice: safe, looser)


def _near_contact(spec: ArmSpec, scene: Scene, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``n`` poses, half of them within 5 mm of contact (either side), and their exact clearance."""
    far = _poses(spec, n // 2, rng)
    near, got = [], 0
    while got < n - n // 2:
        q = _poses(spec, 20 * n, rng)
        keep = q[:, np.abs(clearance(q, spec, scene)) < 0.005]
        near.append(keep)
        got += keep.shape[1]
    q = np.concatenate([far, *near], axis=1)[:, :n]
    return q, clearance(q, spec, scene)


def _safety(spec: ArmSpec, scene: Scene, n: int) -> None:
    rng = np.random.default_rng(1)
    q, exact = _near_contact(spec, scene, n, rng)
    f = field.field_for(spec, scene)
    for dtype in (np.float64, np.float32):
        bound = f.bounds(q.astype(dtype)).min(axis=0)
        assert (bound <= exact).all()  # a colliding pose is never called free
        assert (bound >= exact - f.width - 1e-4).all()  # and the bound is within the stated width
        verdict = field.arm_clearance(q.astype(dtype), spec, scene) <= 0
        assert np.array_equal(verdict, clearance(q.astype(dtype), spec, scene) <= 0)  # no false alarm either
    # python-fcl judges a sample of the poses within 5 mm: the bound is never above its distance
    a, b, r = arm_segments(q[:, n // 2 :: 50], spec)
    boxes = [fcl_box(box) for box in scene.boxes] + [fcl_capsule(np.array(r.a), np.array(r.b), r.radius) for r in scene.rounds]
    theirs = np.array(
        [
            [min(fcl_distance(fcl_capsule(a[s, :, i], b[s, :, i], r[s]), box) for box in boxes) for s in range(len(r))]
            for i in range(a.shape[2])
        ]
    ).min(axis=1)
    bound = f.bounds(q[:, n // 2 :: 50]).min(axis=0)
    free = theirs > 1e-6
    assert free.mean() > 0.3 and (~free).any()
    assert (bound[free] <= theirs[free] + 1e-4).all() and (bound[~free] <= 0).all()  # fcl: GJK, to 0.1 mm


@pytest.mark.parametrize("name", ARMS)
def test_the_field_never_calls_a_colliding_pose_free(name):
    """20,000 poses, half of them within 5 mm of contact (the slow test: 200,000)."""
    _safety(ARMS[name], TABLE, 20_000)


def test_the_field_never_calls_a_colliding_pose_free_around_a_seated_person():
    """Spheres and capsules (a head, a torso, upper arms) beside the robot's box torso."""
    _safety(ArmSpec(), PERSON, 20_000)


@pytest.mark.slow
@pytest.mark.parametrize("name", ARMS)
@pytest.mark.parametrize("where", ["table", "person"])
def test_the_field_never_calls_a_colliding_pose_free_on_200000_poses(name, where):
    _safety(ARMS[name], TABLE if where == "table" else PERSON, 200_000)


def test_a_pose_that_is_not_a_number_has_no_clearance_either_way():
    """A failed inverse kinematics gives NaN angles: NaN with the field or without it, never an error."""
    q = np.full((3, 1500), np.nan)
    q[:, ::2] = 0.1
    with_field = field.group_clearance(q, ArmSpec(), TABLE, use_field=True)
    exact = field.exact_group_clearance(q, ArmSpec(), TABLE)
    assert np.array_equal(np.isnan(with_field), np.isnan(exact)) and np.isnan(with_field[1:, 1::2]).all()  # the shoulder: no q


@pytest.mark.parametrize("name", ARMS)
def test_the_bound_of_one_pose_is_the_batched_bound(name):
    """A planner's one-state lookup (Python floats) reads the same vertex and gives the same bound."""
    spec = ARMS[name]
    f = field.field_for(spec, TABLE, progress=False)
    q = _poses(spec, 2000, np.random.default_rng(8))
    q[:, :5] = spec.qlim[:, :1]  # the grid's corners and edges too
    q[:, 5:10] = spec.qlim[:, 1:]
    batched = f.bounds(q).min(axis=0)
    one = np.array([f.bound_one(tuple(q[:, i])) for i in range(q.shape[1])])
    assert np.abs(one - batched).max() < 1e-12
    assert np.isnan(f.bound_one((np.nan, 0.1, 0.1)))


SMALL = Scene((Box("block", (0.3, 0.0, -0.3), (0.2, 0.2, 0.2)),), name="block")


def _forget() -> None:
    field._FIELDS.clear()
    field._LOOKED.clear()
    field._LAST[0] = (None, None, None)


def test_a_field_is_cached_on_disk_and_read_back_without_building(small_fields, monkeypatch):
    spec = ArmSpec()
    assert not field.has_field(spec, SMALL)
    built = field.field_for(spec, SMALL)
    files = list((small_fields / "fields").glob("*.npz"))
    assert len(files) == 1 and field.has_field(spec, SMALL)
    _forget()
    monkeypatch.setattr(field, "build", lambda *a, **k: pytest.fail("built again"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again = field.field_for(spec, SMALL)
    for g, h in zip(built.groups, again.groups, strict=True):
        np.testing.assert_array_equal(g.values, h.values)


def test_a_field_another_process_builds_is_found_later(small_fields, monkeypatch):
    # A run's main process asks before its workers have built the field; its planner must find it afterwards
    # (it once kept the first answer for good and computed every planning state exactly).
    spec, now = ArmSpec(), [100.0]
    monkeypatch.setattr(field.time, "monotonic", lambda: now[0])
    assert not field.has_field(spec, SMALL)
    path = field._cache_path(field.field_key(spec, SMALL))
    path.parent.mkdir(parents=True, exist_ok=True)
    field._save(path, field.build(spec, SMALL, progress=False))  # as a worker process would
    now[0] += 0.5 * field.LOOK_AGAIN_S
    assert not field.has_field(spec, SMALL)  # not looked for again at once: a single env's every step asks
    now[0] += field.LOOK_AGAIN_S
    assert field.has_field(spec, SMALL)
    path.unlink()
    now[0] += 10 * field.LOOK_AGAIN_S
    assert field.has_field(spec, SMALL)  # found once: remembered


@pytest.mark.parametrize("damage", ["cut short", "a value changed", "another scene's file", "not a zip"])
def test_a_corrupt_or_foreign_cache_file_is_rebuilt_with_a_warning(small_fields, damage):
    spec = ArmSpec()
    other = Scene((Box("far", (0.0, 0.0, 2.0), (0.1, 0.1, 0.1)),), name="far")
    good = field.field_for(spec, SMALL)
    path = next((small_fields / "fields").glob("*.npz"))
    raw = path.read_bytes()
    if damage == "cut short":
        path.write_bytes(raw[: len(raw) // 2])
    elif damage == "a value changed":  # the last group's values, raised: the hash no longer matches
        with np.load(path) as z:
            arrays = dict(z)
        last = max(k for k in arrays if k.endswith("_values"))
        arrays[last] = arrays[last] + np.float32(0.5)
        with open(path, "wb") as f:
            np.savez(f, **arrays)
    elif damage == "another scene's file":
        field.field_for(spec, other)
        foreign = next(p for p in (small_fields / "fields").glob("*.npz") if p != path)
        path.write_bytes(foreign.read_bytes())
    else:
        path.write_text("not a field")
    _forget()
    with pytest.warns(UserWarning, match="not used"):
        again = field.field_for(spec, SMALL)
    for g, h in zip(good.groups, again.groups, strict=True):
        np.testing.assert_array_equal(g.values, h.values)
    _forget()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        field.field_for(spec, SMALL)  # the rebuilt file is good


def test_a_field_that_cannot_be_cached_still_works(small_fields, monkeypatch):
    (small_fields / "fields").write_text("a file where the folder should be")
    with pytest.warns(UserWarning, match="not cached"):
        f = field.field_for(ArmSpec(), SMALL)
    q = _poses(ArmSpec(), 1000, np.random.default_rng(2))
    assert (f.bounds(q).min(axis=0) <= clearance(q, ArmSpec(), SMALL)).all()


_BOUNDS_CHECKED = """
import numpy as np
from assistive_arm_gym.sim import field, step, via
from assistive_arm_gym.sim.arm import ArmSpec
from assistive_arm_gym.sim.lanes import Lanes
from assistive_arm_gym.sim.scene import Scene, clearance
spec, scene = ArmSpec(), Scene.from_file("examples/scenes/table.toml")
f = field.field_for(spec, scene, progress=False)
odd = np.array([[np.nan, np.inf, -np.inf, 1e30, -1e30, 0.3], [0.1, np.nan, 0.2, -1e30, 1e30, np.inf],
                [0.2, 0.3, np.nan, 0.0, 0.0, -np.inf]])
for dtype in (np.float32, np.float64):
    q = odd.astype(dtype)
    b = f.bounds(q)
    assert np.isnan(b[1:, :2]).all() and np.isnan(b[2, 2]) and not np.isnan(b[:, 3:5]).any()  # a NaN angle's groups NaN
    clearance(q, spec, scene)
    lanes = Lanes.start(spec, np.tile(spec.home, (2048, 1)), np.tile([0.3, 0.0, 0.2], (2048, 1)), dtype=dtype, scene=scene)
    old = lanes.q.copy()
    lanes.q[:, :6] = q
    step._collide(lanes, lanes.q, old, spec, scene, None)  # the compiled carry with the field (2,048 lanes)
odd_plan = np.concatenate([odd, odd[:, ::-1], np.zeros((3, 6))])
rng = np.random.default_rng(0)
q0, qg = (rng.uniform(spec.qlim[:, 0], spec.qlim[:, 1], (300, 3)).T for _ in range(2))
plan = via.via_plan(q0, qg, rng.uniform(-1, 1, (3, 300)), spec)[0]
verdict = via.path_is_clear(np.concatenate([odd_plan, plan], axis=1), spec, scene)  # the compiled proof
assert not verdict[:6].any() and 0 < verdict[6:].sum() < 300
print("ok")
"""


def test_the_compiled_lookups_stay_in_bounds_for_any_angle(tmp_path):
    """NaN and infinite angles read a vertex inside the field: numba checks every index here (NUMBA_BOUNDSCHECK),
    which it does not in a run, where an index out of bounds would read another array's memory."""
    import os
    import subprocess
    import sys

    from tests.helpers import ROOT

    env = {**os.environ, "NUMBA_BOUNDSCHECK": "1", "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    out = subprocess.run([sys.executable, "-c", _BOUNDS_CHECKED], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-3000:]
