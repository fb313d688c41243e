"""The "checked_via" action mode: a joint-space via motion whose path is proven clear of the scene before the arm
moves, else the nearest candidate via whose path is, else no motion at all."""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
import pytest

from assistive_arm_gym.evaluation.evaluator import evaluate_policies
from assistive_arm_gym.sim import step as core
from assistive_arm_gym.sim import via
from assistive_arm_gym.sim.arm import ArmSpec
from assistive_arm_gym.sim.ik import inverse_kinematics
from assistive_arm_gym.sim.lanes import Lanes
from assistive_arm_gym.sim.objectives import ObjectiveConfig
from assistive_arm_gym.sim.scene import Scene, clearance
from assistive_arm_gym.sim.tasks import paper_task, sample_tasks
from tests.helpers import ROOT

TABLE = Scene.from_file(ROOT / "examples" / "scenes" / "table.toml")
SPEC = ArmSpec()


class _Via:
    obs_mode = "paper"

    def __init__(self, u, mode="checked_via"):
        self.u, self.action_mode, self.name = np.asarray(u, float), mode, f"{mode} {u}"

    def act(self, obs):
        return np.broadcast_to(self.u, np.asarray(obs).shape[:-1] + (3,))


def _ends(tasks):
    q0 = np.array([t.start_q for t in tasks], dtype=np.float64).T
    qg = inverse_kinematics(np.array([t.goal for t in tasks], dtype=np.float64), SPEC).q.T
    return q0, qg


def _dense_clearance(plan, points=2049):
    s = np.linspace(0.0, 1.0, points)
    q = np.stack([via.bezier(plan, np.full(plan.shape[1], x), SPEC)[0] for x in s])  # (points, 3, N)
    return clearance(q.transpose(1, 0, 2).reshape(3, -1), SPEC, TABLE).reshape(points, -1).min(axis=0)


def test_a_path_proven_clear_never_touches_and_clear_paths_are_proven():
    tasks = sample_tasks(np.random.default_rng(3), 300, SPEC, scene=TABLE, line_collides_share=0.5)
    q0, qg = _ends(tasks)
    u = np.random.default_rng(4).uniform(-1, 1, size=(3, len(tasks)))
    plan, _ = via.via_plan(q0, qg, u, SPEC)
    proven = via.path_is_clear(plan, SPEC, TABLE)
    dense = _dense_clearance(plan)
    touching = dense <= 0
    assert touching.sum() > 30 and proven.sum() > 30  # both kinds are there
    assert not (proven & touching).any()  # sound: a proof is never wrong at 2,049 points
    roomy = dense > 0.005
    assert proven[roomy].mean() > 0.95  # and it proves nearly every path that keeps 5 mm away


def test_a_paths_verdict_is_its_own_whatever_the_batch_the_thread_or_a_nan_beside_it():
    """The proof keeps its points from call to call (one pool per thread): a path's verdict must not depend on
    which paths were checked with it or before it, nor on another thread checking paths at the same time."""
    from concurrent.futures import ThreadPoolExecutor

    tasks = sample_tasks(np.random.default_rng(11), 400, SPEC, scene=TABLE, line_collides_share=0.5)
    q0, qg = _ends(tasks)
    plan, _ = via.via_plan(q0, qg, np.random.default_rng(12).uniform(-1, 1, size=(3, len(tasks))), SPEC)
    whole = via.path_is_clear(plan, SPEC, TABLE)
    assert 0.2 < whole.mean() < 0.9  # both verdicts are there
    pieces = np.concatenate([via.path_is_clear(plan[:, i : i + 37], SPEC, TABLE) for i in range(0, len(tasks), 37)])
    np.testing.assert_array_equal(pieces, whole)
    with ThreadPoolExecutor(4) as pool:
        runs = list(pool.map(lambda p: via.path_is_clear(p, SPEC, TABLE), [plan, plan[:, ::-1], plan, plan[:, ::-1]]))
    for k, run in enumerate(runs):
        np.testing.assert_array_equal(run, whole if k % 2 == 0 else whole[::-1])
    odd = plan.copy()
    odd[4, :3] = [np.nan, np.inf, -np.inf]  # a NaN or infinite control point proves nothing
    verdict = via.path_is_clear(odd, SPEC, TABLE)
    assert not verdict[:3].any()
    np.testing.assert_array_equal(verdict[3:], whole[3:])


def test_the_proofs_points_are_the_paths_the_arm_follows_bit_for_bit():
    """The proof evaluates the Bézier in a compiled loop (``bezier``), the step and the timing in numpy
    (``bezier_q``, ``bezier_rate``): one formula written twice, so they must agree exactly."""
    rng = np.random.default_rng(13)
    q0, qg = (rng.uniform(SPEC.qlim[:, 0] - 0.5, SPEC.qlim[:, 1] + 0.5, (500, 3)).T for _ in range(2))  # some beyond
    plan, _ = via.via_plan(q0, qg, rng.uniform(-1, 1, (3, 500)), SPEC)
    s = np.concatenate([[0.0, 1.0, 0.5], rng.uniform(0, 1, 497)])
    q, rate = via.bezier(plan, s, SPEC)
    np.testing.assert_array_equal(q, np.clip(via.bezier_q(plan, s), SPEC.qlim[:, :1], SPEC.qlim[:, 1:]))
    np.testing.assert_array_equal(rate, via.bezier_rate(plan, s))


def test_checked_via_goes_around_where_the_plain_via_goes_through_the_table():
    p1 = paper_task("P1", SPEC)
    ev = evaluate_policies([_Via((0, 0, 0), "joint_via"), _Via((0, 0, 0))], [p1], SPEC, scene=TABLE, record=True)
    assert ev.collision[0, 0] and not ev.success[0, 0]
    assert ev.success[1, 0] and not ev.collision[1, 0]
    # it took the clear candidate nearest to u = 0
    q0, qg = _ends([p1])
    free = via.free_candidates(q0, qg, SPEC, TABLE)[0]
    gap = np.square(via.VIA_CANDIDATES).sum(axis=1)
    best = via.VIA_CANDIDATES[np.argmin(np.where(free, gap, np.inf))]
    plan, _ = via.via_plan(q0, qg, best[:, None], SPEC)
    assert ev.trajectories is not None
    n = int(ev.trajectories.steps[1, 0])
    q = ev.trajectories.q[1, 0, : n + 1]
    mid = via.bezier(plan, np.array([0.5]), SPEC)[0][:, 0]
    assert np.min(np.linalg.norm(q - mid, axis=1)) < 0.05  # passes by the candidate's via point


def test_random_first_actions_never_collide_and_reach_at_least_as_often():
    tasks = sample_tasks(np.random.default_rng(5), 200, SPEC, scene=TABLE, line_collides_share=0.5)
    rng = np.random.default_rng(6)
    us = [rng.uniform(-0.5, 0.5, size=3) for _ in range(4)]
    plain = evaluate_policies([_Via(u, "joint_via") for u in us], tasks, SPEC, scene=TABLE)
    checked = evaluate_policies([_Via(u) for u in us], tasks, SPEC, scene=TABLE)
    assert plain.collision.sum() > 50 and checked.collision.sum() == 0
    assert (checked.success.sum(axis=1) >= plain.success.sum(axis=1)).all()
    assert checked.success.mean() > 0.95


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_without_a_scene_it_is_the_plain_via(dtype):
    tasks = sample_tasks(np.random.default_rng(7), 30, SPEC)
    u = np.random.default_rng(8).uniform(-1, 1, size=(30, 3)).astype(dtype)
    runs = []
    for mode in ("joint_via", "checked_via"):
        lanes = Lanes.start(SPEC, np.array([t.start_q for t in tasks]), np.array([t.goal for t in tasks]), dtype=dtype)
        qs = []
        for _ in range(60):
            core.step(lanes, u, SPEC, ObjectiveConfig(), action_mode=mode)
            qs.append(lanes.q.copy())
        runs.append(np.array(qs))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_with_no_clear_candidate_the_arm_stays_where_it_is(monkeypatch):
    p1 = paper_task("P1", SPEC)
    # one candidate only, the straight line through the table
    monkeypatch.setattr(via, "VIA_CANDIDATES", np.zeros((1, 3)))
    monkeypatch.setattr(via, "_FREE", OrderedDict())
    ev = evaluate_policies([_Via((0, 0, 0))], [p1], SPEC, scene=TABLE, record=True)
    assert not ev.collision[0, 0] and not ev.success[0, 0]
    assert ev.trajectories is not None
    q = ev.trajectories.q[0, 0, : int(ev.trajectories.steps[0, 0]) + 1]
    np.testing.assert_allclose(q, np.broadcast_to(p1.start_q, q.shape), atol=1e-12)


def test_the_candidates_are_remembered_per_motion_and_the_memory_is_bounded(monkeypatch):
    monkeypatch.setattr(via, "_FREE", OrderedDict())
    monkeypatch.setattr(via, "_FREE_SIZE", 5)
    tasks = sample_tasks(np.random.default_rng(9), 8, SPEC, scene=TABLE, line_collides_share=0.5)
    q0, qg = _ends(tasks)
    first = via.free_candidates(q0, qg, SPEC, TABLE)
    assert len(via._FREE) == 1 and len(via._FREE[(SPEC, TABLE)]) == 5
    again = via.free_candidates(q0[:, ::-1], qg[:, ::-1], SPEC, TABLE)
    np.testing.assert_array_equal(again, first[::-1])
    m = len(via.VIA_CANDIDATES)
    plan, _ = via.via_plan(q0[:, :1].repeat(m, 1), qg[:, :1].repeat(m, 1), via.VIA_CANDIDATES.T, SPEC)
    np.testing.assert_array_equal(first[0], via.path_is_clear(plan, SPEC, TABLE))
