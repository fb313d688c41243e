"""The scene: boxes from a file, the arm's clearance to them (against python-fcl), collisions in the one core."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import assistive_arm_gym  # noqa: F401  (registers the env id)
from assistive_arm_gym.evaluation.evaluator import evaluate_policies
from assistive_arm_gym.evaluation.results import COLLISION_VIOLATION
from assistive_arm_gym.sim import step as core
from assistive_arm_gym.sim.arm import ArmSpec, DHJoint
from assistive_arm_gym.sim.ik import inverse_kinematics
from assistive_arm_gym.sim.lanes import Lanes
from assistive_arm_gym.sim.scene import Box, Capsule, Scene, Sphere, arm_segments, check_free, clearance, nearest
from assistive_arm_gym.sim.tasks import Task, paper_task, sample_tasks, straight_line_collides
from tests.helpers import ROOT
from tests.sim.fcl_judge import fcl_box, fcl_capsule, fcl_distance, sampled_distance

TABLE = Scene.from_file("examples/scenes/table.toml")


def test_clearance_matches_python_fcl_on_10000_random_configurations_and_boxes():
    rng = np.random.default_rng(0)
    spec = ArmSpec(
        joints=(
            DHJoint(a=0.05, d=0.1, alpha=np.pi / 2, radius=0.04),  # both parts of a row: two capsules
            DHJoint(a=0.28, d=0.0, alpha=0.0, radius=0.03),
            DHJoint(a=0.26, d=0.02, alpha=0.3, offset=0.2, radius=0.025),
        ),
        hand_radius=0.05,
    )
    q = rng.uniform(-np.pi, np.pi, (3, 1000))
    scene = Scene(
        tuple(
            Box(f"b{i}", tuple(rng.uniform(-0.6, 0.6, 3)), tuple(rng.uniform(0.02, 0.8, 3)), float(rng.uniform(-np.pi, np.pi)))
            for i in range(10)
        )
    )
    ours = clearance(q, spec, scene, per_box=True)  # (6 parts, 10 boxes, 1000 configurations), one call
    a, b, r = arm_segments(q, spec)
    boxes = [fcl_box(box) for box in scene.boxes]
    theirs = np.empty(ours.shape)
    for s in range(len(r)):
        for i in range(1000):
            capsule = fcl_capsule(a[s, :, i], b[s, :, i], r[s])
            theirs[s, :, i] = [fcl_distance(capsule, box) for box in boxes]
    free = theirs > 0
    assert 0.5 < free.mean() < 0.99  # both cases are exercised
    assert np.array_equal(ours > 0, free)  # the same pairs collide
    err = np.abs(ours - theirs)
    assert (err[free] < 1e-3).mean() >= 0.999
    # Where FCL's GJK strays by over a millimetre, dense sampling sides with ours.
    for s, k, i in np.argwhere(free & (err >= 1e-3)):
        assert abs(ours[s, k, i] - sampled_distance(a[s, :, i], b[s, :, i], r[s], scene.boxes[k])) < 1e-4
    # Inside, the clearance is minus the deepest point's depth (FCL's EPA measures the translation that
    # separates the two, another quantity): checked by sampling.
    for s, k, i in np.argwhere(~free)[:: max(1, int((~free).sum()) // 300)]:
        assert abs(ours[s, k, i] - sampled_distance(a[s, :, i], b[s, :, i], r[s], scene.boxes[k])) < 1e-3


def test_clearance_is_batched_and_float32_agrees():
    rng = np.random.default_rng(1)
    q = rng.uniform(-2, 2, (3, 2000))
    spec = ArmSpec()
    c64 = clearance(q, spec, TABLE)
    c32 = clearance(q.astype(np.float32), spec, TABLE)
    assert c32.dtype == np.float32 and c64.shape == (2000,)
    assert np.abs(c64 - c32).max() < 1e-5
    one = np.array([clearance(q[:, i : i + 1], spec, TABLE)[0] for i in range(50)])
    assert np.allclose(one, c64[:50], atol=1e-12)


def test_box_clearance_is_exact_whatever_the_threshold_and_the_batch():
    rng = np.random.default_rng(2)
    q = rng.uniform(-2, 2, (3, 4000))
    spec = ArmSpec()
    exact = clearance(q, spec, TABLE, per_box=True)
    assert (exact < 0.02).sum() > 200 and (exact > 0.1).sum() > 200
    assert np.array_equal(clearance(q, spec, TABLE, per_box=True, exact_below=0.02), exact)  # boxes: exact everywhere
    assert np.array_equal(clearance(q, spec, TABLE, per_box=True, exact_below=-np.inf), exact)
    # one lane at a time gives the same bits as the batch (the solve is per lane)
    assert np.array_equal(
        np.concatenate([clearance(q[:, i : i + 1], spec, TABLE, per_box=True) for i in range(0, 4000, 97)], axis=2),
        exact[..., ::97],
    )


def test_a_scene_file_is_checked_with_one_clear_line(tmp_path):
    cases = {
        "degenerate": ('[[boxes]]\nname = "x"\ncenter = [0, 0, 0]\nsize = [0.5, 0.0, 0.5]\n', "at least 1 mm"),
        "unknown key": ('[[boxes]]\nname = "x"\ncentre = [0, 0, 0]\nsize = [1, 1, 1]\n', "did you mean 'center'"),
        "missing": ('[[boxes]]\nname = "x"\nsize = [1, 1, 1]\n', "missing 'center'"),
        "twice": ('[[boxes]]\nname = "x"\ncenter = [0, 0, 0]\nsize = [1, 1, 1]\n' * 2, "given twice"),
        "two numbers": ('[[boxes]]\nname = "x"\ncenter = [0, 0]\nsize = [1, 1, 1]\n', "3 numbers"),
        "nan": ('[[boxes]]\nname = "x"\ncenter = [0, nan, 0]\nsize = [1, 1, 1]\n', "finite"),
        "no boxes": ('name = "empty"\n', "[[boxes]]"),
        "not toml": ("[[boxes]\n", "scene"),
    }
    for name, (text, words) in cases.items():
        path = tmp_path / f"{name.replace(' ', '_')}.toml"
        path.write_text(text)
        with pytest.raises(ValueError) as err:
            Scene.from_file(path)
        message = str(err.value)
        assert words in message and str(path) in message and "\n" not in message, (name, message)
    with pytest.raises(ValueError, match="no such scene file"):
        Scene.from_file(tmp_path / "nope.toml")


def test_a_scene_file_round_trips(tmp_path):
    for name in ("table", "torso"):
        scene = Scene.from_file(f"examples/scenes/{name}.toml")
        assert Scene.from_file(scene.to_file(tmp_path / f"{name}.toml")) == scene
        assert Scene.from_dict(scene.to_dict()) == scene


def test_a_straight_line_through_the_arms_least_reach_is_judged_in_a_mesh_scene(tmp_path):
    """A line point inside the desktop arm's least reach has no pose: it touches nothing, in a cylinder's
    (mesh) scene as in a box's, where it used to stop the mesh bound with a NaN."""
    spec = ArmSpec.from_file(ROOT / "examples" / "arms" / "desktop.toml")
    tasks = sample_tasks(np.random.default_rng(0), 60, spec)
    start = np.array([t.start_q for t in tasks])
    line = np.linspace(0, 1, 64)[:, None, None] * (np.array([t.goal for t in tasks]) - _hands(start, spec))[None]
    unposed = ~np.isfinite(inverse_kinematics((_hands(start, spec)[None] + line).reshape(-1, 3), spec).q).all(axis=1)
    assert unposed.any()  # some lines pass where the arm has no pose
    (tmp_path / "can.toml").write_text(
        'name = "can"\n[[cylinders]]\nname = "can"\na = [0.15, 0.05, 0.0]\nb = [0.15, 0.05, 0.1]\nradius = 0.03\n'
    )
    hits = straight_line_collides(tasks, spec, Scene.from_file(tmp_path / "can.toml"))
    assert hits.shape == (60,) and 0 < hits.sum() < 60


def _hands(q: np.ndarray, spec: ArmSpec) -> np.ndarray:
    from assistive_arm_gym.sim.arm import forward_kinematics

    return forward_kinematics(q, spec)


def test_the_table_scene_is_the_papers_table_as_read():
    spec = ArmSpec()
    p1, p2 = paper_task("P1"), paper_task("P2")
    for task in (p1, p2):
        check_free(np.array(task.start_q), np.array(task.goal), spec, TABLE)  # start and goal are free
    # The straight line from Table 3's start to P1 passes through the table's edge.
    assert straight_line_collides([p1, p2], spec, TABLE).tolist() == [True, True]
    clear, part, box = nearest(np.array(p1.start_q), spec, TABLE)
    assert (round(clear, 6), part, box) == (0.02, "shoulder", "box 'torso'")  # the shoulder clears the torso by 2 cm


def test_a_collision_ends_the_episode_as_a_failure():
    env = gym.make("AssistiveArmReach-v0", scene=TABLE, action_mode="hand_velocity")
    obs, info = env.reset(seed=0, options={"task": "P1"})
    assert info["clearance"] > 0 and not info["collision"]
    for _ in range(200):  # straight at the goal: into the table's edge
        obs, _, terminated, truncated, info = env.step(np.clip(obs[:3], -1, 1))
        if terminated or truncated:
            break
    assert terminated and info["collision"] and not info["is_success"] and info["clearance"] <= 0
    # The same actions without a scene reach the goal.
    free = gym.make("AssistiveArmReach-v0", action_mode="hand_velocity")
    obs, info = free.reset(seed=0, options={"task": "P1"})
    for _ in range(200):
        obs, _, terminated, truncated, info = free.step(np.clip(obs[:3], -1, 1))
        if terminated or truncated:
            break
    assert info["is_success"] and not info["collision"] and info["clearance"] == np.inf


def test_a_start_or_goal_inside_a_box_is_refused():
    env = gym.make("AssistiveArmReach-v0", scene=TABLE)
    with pytest.raises(ValueError, match="into box 'table'"):
        env.reset(options={"start": [0.15, 0.3, -0.45], "goal": [0.15, 0.38, -0.36]})
    with pytest.raises(ValueError, match=r"goal puts the hand .* into box 'table'"):
        env.reset(options={"task": Task(paper_task("P1").start_q, (0.15, 0.3, -0.40))})


def test_sampled_tasks_in_a_scene_are_collision_free():
    spec = ArmSpec()
    tasks = sample_tasks(np.random.default_rng(3), 300, spec, scene=TABLE)
    q = np.array([t.start_q for t in tasks]).T
    assert (clearance(q, spec, TABLE) > 0).all()
    env = gym.make("AssistiveArmReach-v0", scene=TABLE)
    for seed in range(20):
        _, info = env.reset(seed=seed)
        assert info["clearance"] > 0


def test_the_evaluator_counts_a_collision_as_infeasible():
    spec = ArmSpec()
    p1 = paper_task("P1")

    class Straight:  # the hand straight at the goal, by the Jacobian's transpose: a controller with no idea of the table
        action_mode = "hand_velocity"
        obs_mode = "paper"

        def act(self, obs):
            return np.clip(obs[:, :3], -1, 1)

    ev = evaluate_policies([Straight()], [p1], spec, scene=TABLE)
    assert ev.collision is not None and ev.collision[0, 0] and not ev.success[0, 0]
    assert ev.constraint[0] >= COLLISION_VIOLATION
    free = evaluate_policies([Straight()], [p1], spec)
    assert free.success[0, 0] and not free.collision[0, 0] and free.constraint[0] == 0


def test_the_core_freezes_a_collided_lane():
    spec = ArmSpec()
    p1 = paper_task("P1")
    lanes = Lanes.start(spec, np.array([p1.start_q] * 2), np.array([p1.goal] * 2), scene=TABLE)
    act = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # lane 0 swings the hanging arm towards the table
    for _ in range(60):
        core.step(lanes, act, spec, scene=TABLE)
    assert lanes.collided.tolist() == [True, False] and lanes.done.tolist() == [True, False]
    q = lanes.q.copy()
    core.step(lanes, act, spec, scene=TABLE)
    assert np.array_equal(lanes.q, q) or not lanes.done[1]
    assert np.array_equal(lanes.q[:, 0], q[:, 0])  # a done lane does not move
    assert not lanes.reached.any()


def test_link_radii_come_from_the_arm_file_and_round_trip(tmp_path):
    spec = ArmSpec.from_file("examples/arms/desktop.toml")
    assert spec.link_radii.tolist() == [0.03, 0.03, 0.03] and spec.hand_sphere == 0.04
    thick = ArmSpec(joints=tuple(DHJoint(**{**vars(j), "radius": 0.05}) for j in spec.joints), hand_radius=0.06)
    back = ArmSpec.from_file(thick.to_file(tmp_path / "thick.toml"))
    assert back == thick and back.link_radii.tolist() == [0.05] * 3 and back.hand_sphere == 0.06
    path = tmp_path / "thick.urdf"
    path.write_text(thick.to_urdf())
    assert ArmSpec.from_urdf(path) == thick
    assert "radius" not in ArmSpec().to_file(tmp_path / "paper.toml").read_text()  # defaults are not written
    with pytest.raises(ValueError, match="radius must be a number in"):
        ArmSpec(joints=tuple(DHJoint(**{**vars(j), "radius": -1.0}) for j in spec.joints))


@pytest.mark.parametrize("n", [400, 1200])  # exact and carried; the field (FIELD_MIN_LANES or more)
def test_the_cores_clearance_is_a_lower_bound_and_every_collision_is_decided_exactly(n):
    """Carried bounds and the field skip the far lanes; collisions are decided as if every lane were computed
    every step."""
    spec = ArmSpec()
    rng = np.random.default_rng(5)
    tasks = sample_tasks(rng, n, spec, scene=TABLE)
    start, goal = np.array([t.start_q for t in tasks]), np.array([t.goal for t in tasks])
    lanes = Lanes.start(spec, start, goal, scene=TABLE)
    ever_hit = np.zeros(len(tasks), bool)
    for _ in range(40):
        act = rng.uniform(-1, 1, (len(tasks), 3))
        before = lanes.done.copy()
        core.step(lanes, act, spec, scene=TABLE)
        exact = clearance(lanes.q, spec, TABLE)
        moved = ~before
        assert (lanes.clearance[moved] <= exact[moved] + 1e-12).all()  # never more than the truth
        assert np.array_equal(lanes.clearance, lanes.group_clearance.min(axis=0))
        assert np.allclose(lanes.clearance[moved & (exact <= 0)], exact[moved & (exact <= 0)], atol=1e-12)
        ever_hit |= moved & (exact <= 0)
    assert ever_hit.any() and np.array_equal(lanes.collided, ever_hit)
    # Lanes started without the scene are computed on their first step in it.
    free = Lanes.start(spec, start[:5], goal[:5])
    core.step(free, np.zeros((5, 3)), spec, scene=TABLE)
    assert np.isfinite(free.clearance).all()


def test_reach_shaping_counts_a_collision_as_a_failed_end():
    from assistive_arm_gym.wrappers import ReachCost, ReachShaping, scalarize

    cost = ReachCost(success_bonus=5.0, terminal=3.0)
    env = ReachShaping(scalarize(gym.make("AssistiveArmReach-v0", scene=TABLE, action_mode="hand_velocity")), cost)
    obs, info = env.reset(options={"task": "P1"})
    for _ in range(200):
        obs, _, terminated, truncated, info = env.step(np.clip(obs[:3], -1, 1))
        if terminated or truncated:
            break
    assert info["collision"] and terminated
    # no success bonus; the terminal cost on the distance left, as when time runs out
    assert info["reach_reward"] == pytest.approx(-(1.0 * info["distance"] + 3.0 * info["distance"]))
    assert (env.episodes, env.failures) == (1, 1)


def test_the_collision_aware_reference_goes_around_the_table():
    pytest.importorskip("ompl", reason="OMPL's Python bindings are not installed (pip install 'ompl>=2')")
    from assistive_arm_gym.evaluation.planning import PlanningError, ScenePlanner
    from assistive_arm_gym.evaluation.reference import MinimumJerkPlanner

    spec = ArmSpec()
    tasks = [paper_task("P1"), paper_task("P2")]
    planner = ScenePlanner(steps=20, spec=spec, scene=TABLE, seconds=2.0)
    plan = planner.plan(np.array([t.start_q for t in tasks]), np.array([t.goal for t in tasks]))
    assert (np.abs(np.diff(plan, axis=1)) <= spec.max_step * (1 + 1e-9)).all()  # within every joint's speed limit
    assert (clearance(plan.reshape(-1, 3).T, spec, TABLE) > 0).all()
    ev = evaluate_policies([planner, MinimumJerkPlanner("cartesian", 20, spec)], tasks, spec, scene=TABLE)
    assert ev.success[0].all() and not ev.collision[0].any()  # around the table's edge
    assert ev.collision[1].all()  # the straight line goes through it
    with pytest.raises(PlanningError, match="touches the scene"):
        inside = inverse_kinematics(np.array([[0.15, 0.3, -0.45]]), spec).q  # the hand inside the table
        planner.plan(inside, np.array([tasks[0].goal]))
    with pytest.raises(ValueError, match="needs the scene"):
        ScenePlanner(spec=spec)


def test_the_planners_one_state_check_gives_the_exact_checks_verdicts():
    """OMPL asks for one state at a time; the field's bound of one pose decides where it proves the state
    free, the exact clearance elsewhere: the same verdicts as the exact check alone (so the same plans)."""
    from assistive_arm_gym.evaluation.planning import ScenePlanner
    from assistive_arm_gym.sim import field

    spec = ArmSpec()
    field.field_for(spec, TABLE, progress=False)
    q = np.random.default_rng(12).uniform(spec.qlim[:, 0], spec.qlim[:, 1], (3000, 3))
    for margin in (0.0, 0.01):
        planner = ScenePlanner(steps=20, spec=spec, scene=TABLE, margin=margin)
        one = np.array([planner._free_state(row) for row in q])
        exact = clearance(q.T, spec, TABLE) > margin
        assert np.array_equal(one, exact) and 300 < one.sum() < 2700


PERSON = Scene.from_file("examples/scenes/seated_person.toml")


def test_spheres_and_capsules_match_python_fcl():
    rng = np.random.default_rng(4)
    spec = ArmSpec()
    rounds = []
    for i in range(8):
        a = rng.uniform(-0.6, 0.6, 3)
        b = a if i % 3 == 0 else a + rng.normal(0.0, 0.2, 3)
        radius = float(rng.uniform(0.02, 0.2))
        rounds.append(Sphere(f"s{i}", tuple(a), radius) if i % 3 == 0 else Capsule(f"c{i}", tuple(a), tuple(b), radius))
    scene = Scene(
        spheres=tuple(r for r in rounds if isinstance(r, Sphere)), capsules=tuple(r for r in rounds if not isinstance(r, Sphere))
    )
    q = rng.uniform(-np.pi, np.pi, (3, 400))
    ours = clearance(q, spec, scene, per_box=True)  # (4 parts, 8 shapes, 400)
    a, b, r = arm_segments(q, spec)
    theirs = np.empty(ours.shape)
    for k, shape in enumerate(scene.shapes):
        obstacle = fcl_capsule(np.array(shape.a), np.array(shape.b), shape.radius)
        for s in range(len(r)):
            for i in range(q.shape[1]):
                theirs[s, k, i] = fcl_distance(fcl_capsule(a[s, :, i], b[s, :, i], r[s]), obstacle)
    free = theirs > 0
    assert 0.3 < free.mean() < 0.99
    assert np.array_equal(ours > 0, free)
    err = np.abs(ours - theirs)
    assert (err[free] < 1e-4).mean() > 0.99  # fcl solves capsules by GJK, to its tolerance
    # Where FCL's GJK strays, dense sampling of both segments sides with ours.
    t = np.linspace(0.0, 1.0, 2001)
    for s, k, i in np.argwhere(free & (err >= 1e-4))[:50]:
        shape = scene.shapes[k]
        x = a[s, :, i, None] + t * (b[s, :, i] - a[s, :, i])[:, None]
        y = np.array(shape.a)[:, None] + t * (np.array(shape.b) - np.array(shape.a))[:, None]
        sampled = np.sqrt(((x[:, :, None] - y[:, None, :]) ** 2).sum(axis=0)).min() - r[s] - shape.radius
        assert ours[s, k, i] <= sampled + 1e-9 and abs(ours[s, k, i] - sampled) < 1e-4


def test_a_scene_file_holds_boxes_spheres_and_capsules(tmp_path):
    assert [PERSON.describe(i) for i in range(len(PERSON.shapes))] == [
        "box 'robot_torso'",
        "sphere 'head'",
        "capsule 'torso'",
        "capsule 'left_upper_arm'",
        "capsule 'right_upper_arm'",
    ]
    assert Scene.from_file(PERSON.to_file(tmp_path / "again.toml")) == PERSON
    assert Scene.from_dict(PERSON.to_dict()) == PERSON
    bad = {
        "radius = 0.0": "radius must be 1 mm to 100 m",
        'radius = "big"': "radius",
        "size = [1, 1, 1]": "unknown key 'size'",
    }
    for line, message in bad.items():
        path = tmp_path / "bad.toml"
        path.write_text(f'[[spheres]]\nname = "head"\ncenter = [0.5, 0.0, 0.0]\n{line}\n')
        with pytest.raises(ValueError, match=message):
            Scene.from_file(path)
    sphere = '[[spheres]]\nname = "x"\ncenter = [0.5, 0, 0]\nradius = 0.1\n'
    path.write_text(sphere + '[[capsules]]\nname = "x"\na = [0, 0, 0]\nb = [0, 0, 1]\nradius = 0.1\n')
    with pytest.raises(ValueError, match="'x' is given twice"):
        Scene.from_file(path)
    path.write_text('[[capsules]]\nname = "arm"\na = [0, 0, 0]\nradius = 0.1\n')
    with pytest.raises(ValueError, match="capsule 1: missing 'b'"):
        Scene.from_file(path)
    path.write_text('name = "empty"\n')
    with pytest.raises(ValueError, match=r"one or more \[\[boxes\]\], \[\[spheres\]\], .* or \[\[meshes\]\]"):
        Scene.from_file(path)


def test_a_goal_in_the_persons_head_is_refused_by_name():
    spec = ArmSpec()
    with pytest.raises(ValueError, match=r"the goal puts the hand .* mm into sphere 'head'"):
        check_free(spec.home, np.array([0.45, 0.2, 0.12]), spec, PERSON)
    tasks = sample_tasks(np.random.default_rng(0), 100, spec, scene=PERSON)
    q = np.array([t.start_q for t in tasks]).T
    assert (clearance(q, spec, PERSON) > 0).all()
