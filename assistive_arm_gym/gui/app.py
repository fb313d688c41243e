"""The simulator GUI on viser: the arm in 3-D, a run's Pareto front, playback, plots, manual control, the real arm.

Every browser tab shows the same state (viser's GUI and scene are the server's); a closed tab
leaves the server running. Nothing here simulates or validates on its own: motions come from
[`rollout`][], goals are checked by
[`check_reachable`][] (the env's own messages), the real arm is driven
by [`run_real_arm`][assistive_arm_gym.hardware.session.run_real_arm] (deploy/real_arm.py's code and checks).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from assistive_arm_gym.evaluation.evaluator import Policy, rollout
from assistive_arm_gym.evaluation.paper_check import miss_text
from assistive_arm_gym.evaluation.reference import MinimumJerkPlanner
from assistive_arm_gym.gui.curves import MotionCurves
from assistive_arm_gym.gui.front_plot import FrontPanel, with_unit
from assistive_arm_gym.gui.real_arm import RealArmPanel, fmt_vec
from assistive_arm_gym.gui.scene_view import GREEN, RED, SceneView
from assistive_arm_gym.hardware.session import check_same_arm
from assistive_arm_gym.loading.run import load_run
from assistive_arm_gym.policies.network import read_selected
from assistive_arm_gym.rundir.contents import Front, read_heldout, read_reference, run_kind
from assistive_arm_gym.rundir.files import RunError
from assistive_arm_gym.sim.arm import ArmSpec, forward_kinematics
from assistive_arm_gym.sim.ik import inverse_kinematics
from assistive_arm_gym.sim.objectives import OBJECTIVE_NAMES, ObjectiveConfig
from assistive_arm_gym.sim.scene import Scene
from assistive_arm_gym.sim.tasks import Task, check_reachable, check_start_q, default_task, paper_task, reachable_paper_tasks
from assistive_arm_gym.util.strict import cut

__all__ = ["GuiState", "GuiRun", "ArmGui", "RunProblem", "check_gui_run", "run_problem"]

PROFILE_BUTTONS = ("glass_of_water", "empty_bottle", "shortest_path", "balanced")
REFERENCES = {"reference: joint space": "joint", "reference: straight line": "cartesian"}
TEXT_EVERY = 5
"""While a motion plays, its text (time, hand) is rewritten every this many frames (4 a second, from the first), and on
the last: a browser re-lays the panel out for each rewrite, which cost about 60 ms a frame without a GPU."""


def fmt_objectives(values) -> str:
    """How the GUI shows (f_time, f_distance, f_stability): in their units, three significant digits each."""
    return ", ".join(with_unit(k, v) for k, v in zip(OBJECTIVE_NAMES, values))


class RunProblem(RunError):
    """A run directory the GUI cannot show; its text says what is wrong and what to do, in one sentence."""


@dataclass(frozen=True)
class GuiRun:
    """A MOEA run as the GUI shows it: its front (ids and objectives) and the members' policies, the scene it
    was trained in, its profile picks (``selected.json``), the front's held-out objectives and the classical
    reference family (names and objectives); each of the last two ``None`` if the run has none."""

    front: Front
    policies: list
    scene: Scene | None
    selected: dict
    heldout: np.ndarray | None
    reference: tuple[list[str], np.ndarray] | None


def check_gui_run(run_dir: str, spec: ArmSpec) -> GuiRun:
    """The finished MOEA run at ``run_dir``, read whole, if the GUI can show it for the arm ``spec``; else
    ``ValueError`` naming both arms for a run of another arm, or `RunProblem` for a directory that holds
    no run it can show (see `run_problem`)."""
    try:  # all or nothing: a damaged file leaves no half-loaded run
        run = load_run(run_dir, "moea")
        selected, held, ref = read_selected(run_dir), read_heldout(run_dir), read_reference(run_dir)
        heldout = None
        if held is not None:  # read strictly, as front.csv is
            where = {r.get("id"): i for i, r in enumerate(held[0])}
            lacking = [c for c in run.front.ids if c not in where]
            if lacking:
                raise RunError(f"{run_dir}/heldout.csv: no row for the front's member {lacking[0]!r}")
            heldout = held[1][[where[c] for c in run.front.ids]]
    except Exception as exc:  # whatever a missing or damaged file raises
        raise run_problem(run_dir, exc) from None
    check_same_arm(run, spec, f"run {run_dir}", "the GUI")
    reference = None if ref is None else ([str(r.get("name", "")) for r in ref[0]], ref[1])
    return GuiRun(run.front, run.policies, run.scene, selected, heldout, reference)


def run_problem(run_dir: str, exc: Exception) -> RunProblem:
    """Why the GUI cannot show ``run_dir`` (``exc``: what reading it raised) and what to do, as one sentence."""
    path = Path(run_dir)
    if not path.is_dir():
        text = f"{run_dir}: no such run directory; give a run's path (`assistive-arm train --out DIR` makes one)"
    elif not (path / "config.json").is_file():
        text = f"{run_dir} holds no trained run (no config.json): train one with `assistive-arm train --out {run_dir}`"
    elif not (path / "front.csv").is_file() and (path / "checkpoint.pkl").is_file():
        text = (
            f"{run_dir} holds a training that has not finished (no front.csv): wait for it to end, or continue "
            f"a stopped one with `assistive-arm train --resume {run_dir}`"
        )
    elif _holds_rl_run(path):
        text = f"{run_dir} is an RL run, and the GUI shows a MOEA run's front: train one with `assistive-arm train --out DIR`"
    else:
        text = (
            f"{run_dir} holds a run the GUI cannot read ({cut(str(exc), 200)}): train it again "
            f"(`assistive-arm train --out {run_dir} --overwrite` and its other flags) or load another run"
        )
    return RunProblem(text)


def _holds_rl_run(path: Path) -> bool:
    try:
        return run_kind(path) == "rl"
    except RunError:  # its config.json is damaged: not known
        return False


@dataclass
class GuiState:
    """What the GUI shows: the controller, the task, the motion, the frame."""

    label: str = ""
    policy: Any = None
    start_q: np.ndarray = field(default_factory=lambda: np.zeros(3))
    goal: np.ndarray = field(default_factory=lambda: np.zeros(3))
    q: np.ndarray | None = None
    hand: np.ndarray | None = None
    frame: int = 0
    playing: bool = False
    summary: str = ""
    """The motion's steps, whether it arrived, its objectives on this task."""


class ArmGui:
    """Builds the GUI on a ``viser.ViserServer`` and keeps it in step with `GuiState`: the 3-D view
    (``view``, a `SceneView`), the controller, task and motion folders, and the manual
    and real-arm folders (``real_arm``, a `RealArmPanel`)."""

    def __init__(
        self,
        server,
        run_dir: str | None = None,
        calibration: str | None = None,
        serial_url: str | None = None,
        arm_controls: bool = True,
        spec: ArmSpec | None = None,
        run: GuiRun | RunProblem | None = None,
        scene: Scene | None = None,
    ):
        self.server, self.spec, self.scene = server, spec or ArmSpec(), scene
        self.state = GuiState()
        self.lock = threading.RLock()
        self.run: GuiRun | None = None
        self.selected: dict = {}
        self.paper_tasks, first = reachable_paper_tasks(self.spec), default_task(self.spec)
        self.state.start_q, self.state.goal = np.asarray(first.start_q, float), np.asarray(first.goal, float)
        self.view = SceneView(server, self.spec, scene, self.state.goal)
        self.view.goal_gizmo.on_update(
            self._locked(lambda _: self.set_goal(np.asarray(self.view.goal_gizmo.position, float), from_gizmo=True))
        )
        self.view.start_gizmo.position = tuple(self._start_hand())
        self.view.start_gizmo.on_update(
            self._locked(lambda _: self.set_start_hand(np.asarray(self.view.start_gizmo.position, float)))
        )
        self._build_gui()
        self.real_arm = RealArmPanel(
            server,
            self.spec,
            scene,
            self.state.start_q,
            self.state.goal,
            draw_arm=self.view.draw_arm,
            motion=lambda: self.state.q,
            pause=lambda: setattr(self.state, "playing", False),
            locked=self._locked,
            calibration=calibration,
            serial_url=serial_url,
            arm_controls=arm_controls,
        )
        self.load_run(run_dir, run)
        self._player = threading.Thread(target=self._play_loop, daemon=True)
        self._player.start()

    def shutdown(self, timeout: float = 10.0) -> None:
        """Before the server goes: stop a motion being sent to the arm (as STOP does), wait for it to stop
        the servos and close the port, and remove what the sends wrote (`RealArmPanel.shutdown`)."""
        self.real_arm.shutdown(timeout)

    # ---- GUI panel ---------------------------------------------------------------------
    def _build_gui(self) -> None:
        """The Controller, Task and Motion folders and their callbacks."""
        g = self.server.gui
        with g.add_folder("Controller"):
            self.run_text = g.add_text("run directory", initial_value="")
            self.load_button = g.add_button("Load run")
            self.status = g.add_markdown("")
            self.profile_buttons = {name: g.add_button(name) for name in PROFILE_BUTTONS}
            self.choice = g.add_dropdown("controller", options=tuple(REFERENCES), initial_value=next(iter(REFERENCES)))
            self.selection = g.add_markdown("")
        self.front = FrontPanel(self.server, self._locked, self._select_and_play)
        with g.add_folder("Task"):
            self.p1_button, self.p2_button = g.add_button("P1"), g.add_button("P2")
            self.p1_button.disabled, self.p2_button.disabled = "P1" not in self.paper_tasks, "P2" not in self.paper_tasks
            self.start_input = g.add_vector3("start hand (m)", initial_value=tuple(np.round(self._start_hand(), 4)), step=0.001)
            self.goal_input = g.add_vector3("goal (m)", initial_value=tuple(np.round(self.state.goal, 4)), step=0.001)
            self.task_message = g.add_markdown("")
        with g.add_folder("Motion"):
            self.play_button = g.add_button("Play")
            self.pause_button = g.add_button("Pause")
            self.step_button = g.add_button("Step")
            # a float slider: viser casts a client's value to the initial value's type, and int(1e308), a
            # 309-digit int, would be broadcast to every client and break msgpack (the GUI dead for all)
            self.time_slider = g.add_slider("frame", min=0.0, max=1.0, step=1.0, initial_value=0.0)
            self.motion_text = g.add_markdown("")
        with g.add_folder("Curves"):
            self.curves = MotionCurves(self.server)

        self.load_button.on_click(self._locked(lambda _: self.load_run(self.run_text.value)))
        for name, button in self.profile_buttons.items():
            button.on_click(self._locked(lambda _, n=name: self.select_profile(n)))
        self.choice.on_update(self._locked(lambda _: self.select(self.choice.value)))
        self.p1_button.on_click(self._locked(lambda _: self.set_task(paper_task("P1", self.spec))))
        self.p2_button.on_click(self._locked(lambda _: self.set_task(paper_task("P2", self.spec))))
        self.goal_input.on_update(self._locked(lambda _: self.set_goal(np.asarray(self.goal_input.value, float))))
        self.start_input.on_update(self._locked(lambda _: self.set_start_hand(np.asarray(self.start_input.value, float))))
        self.play_button.on_click(lambda _: self.play())
        self.pause_button.on_click(lambda _: setattr(self.state, "playing", False))
        self.step_button.on_click(lambda _: self.show_frame(min(self.state.frame + 1, int(self.time_slider.max))))
        self.time_slider.on_update(self._locked(lambda _: self._slid()))

    def _locked(self, callback):
        """viser runs synchronous callbacks in a thread pool, several at once and in no fixed order (a
        drag sends many updates): each takes the GUI's lock and only then reads the widgets, so the
        last one to run acts on their newest values, never an older one. STOP does not wait for it.
        A value no widget of this page would send (a client's own message: NaN, 1e308, a string) is refused
        in the status line."""

        def run(event) -> None:
            with self.lock:
                try:
                    callback(event)
                except (ValueError, TypeError, OverflowError) as exc:
                    self.status.content = f"**refused**: {cut(f'{type(exc).__name__}: {exc}')}"

        return run

    # ---- controllers -------------------------------------------------------------------
    def load_run(self, run_dir: str | None, run: GuiRun | RunProblem | None = None) -> None:
        """Load a MOEA run's front (``run``: it, already read, or why it could not be) or say why not and what to
        do; the planners stay selectable."""
        self.run, self.selected, self.heldout = None, {}, None
        options = list(REFERENCES)
        if run_dir:
            self.run_text.value = str(run_dir)
            loaded: GuiRun | ValueError
            try:
                loaded = check_gui_run(run_dir, self.spec) if run is None else run
            except ValueError as exc:  # a missing, foreign or damaged directory must not take the server down
                loaded = exc
            if isinstance(loaded, GuiRun):
                self.run, self.selected, self.heldout = loaded, loaded.selected, loaded.heldout
                options = [*loaded.front.ids, *REFERENCES]
                self.status.content = f"**{run_dir}**: {len(loaded.front.ids)} controllers on the front"
            else:
                why = cut(str(loaded), 800)  # room for what is wrong and what to do
                self.status.content = f"**cannot load**: {why}; until then, the classical reference planners only"
        else:
            self.status.content = "no run loaded: the classical reference planners only"
        for b in self.profile_buttons.values():
            b.disabled = self.run is None
        self.choice.options = tuple(options)
        if self.run is None:
            self.front.set_run([], np.zeros((0, 3)), {}, None, None)
        else:
            picks = {n: s["id"] for n, s in self.selected.items() if isinstance(s, dict) and "id" in s}
            self.front.set_run(self.run.front.ids, self.run.front.F, picks, self.heldout, self.run.reference)
        pick = self.selected.get("balanced", {}).get("id")
        self.select(pick if pick in options else options[0])

    def _select_and_play(self, key: str) -> None:
        """A front member chosen on the plot: selected, and its motion played."""
        self.select(key)
        self.play()

    def select_profile(self, name: str) -> None:
        sel = self.selected.get(name)
        if sel is None:
            self.selection.content = f"no pick for {name} in this run"
            return
        self.select(sel["id"], profile=name)

    def select(self, key: str, profile: str | None = None) -> None:
        """Choose an evolved controller (its id) or a reference planner, and roll it out."""
        with self.lock:
            if key in REFERENCES:
                policy: Policy | Any = MinimumJerkPlanner(REFERENCES[key], 40, self.spec)  # type: ignore[arg-type]
                text = f"**{key}** (IK + minimum jerk over 40 control periods)"
            elif self.run is not None and key in self.run.front.ids:
                i = self.run.front.ids.index(key)
                policy = self.run.policies[i]
                picked = [n for n, s in self.selected.items() if s.get("id") == key]
                text = (
                    f"**{key}**"
                    + (f" (pick for {', '.join(picked)})" if picked else "")
                    + f": {fmt_objectives(self.run.front.F[i])}"
                )
            else:
                self.selection.content = f"unknown controller {key!r}"
                return
            if self.choice.value != key:
                self.choice.value = key
            if profile:
                text = f"profile **{profile}** → " + text
            self.state.policy, self.state.label = policy, key
            self.selection.content = text
            self.front.draw(chosen=key)
            self.update_motion()

    # ---- task and motion ---------------------------------------------------------------
    def _start_hand(self) -> np.ndarray:
        return forward_kinematics(self.state.start_q, self.spec)

    def set_task(self, task: Task) -> None:
        with self.lock:
            self.state.start_q, self.state.goal = np.asarray(task.start_q, float), np.asarray(task.goal, float)
            self.start_input.value = tuple(np.round(self._start_hand(), 4))
            self.goal_input.value = tuple(np.round(self.state.goal, 4))
            self.view.goal_gizmo.position = tuple(self.state.goal)
            self.view.start_gizmo.position = tuple(self._start_hand())
            self.update_motion()

    def set_goal(self, goal: np.ndarray, from_gizmo: bool = False) -> None:
        """A new goal: refused with the env's own message (marker red, nothing runs) if unreachable."""
        with self.lock:
            try:
                goal = check_reachable(goal, self.spec, "goal")
                self.view.check_task_free(self.state.start_q, goal)
            except ValueError as exc:
                self.view.goal_marker.position = tuple(goal)
                self.view.goal_marker.color = RED
                self.task_message.content = f"**refused**: {exc}"
                return
            self.view.goal_marker.color = GREEN
            self.task_message.content = "goal reachable"
            if np.allclose(goal, self.state.goal, atol=1e-6):
                return
            self.state.goal = goal
            if not from_gizmo:
                self.view.goal_gizmo.position = tuple(goal)
            elif not np.allclose(np.asarray(self.goal_input.value), np.round(goal, 4)):
                self.goal_input.value = tuple(np.round(goal, 4))
            self.update_motion()

    def set_start_hand(self, hand: np.ndarray) -> None:
        with self.lock:
            if np.allclose(hand, np.round(self._start_hand(), 4), atol=1e-4):
                return
            try:
                hand = check_reachable(hand, self.spec, "start")
                q = check_start_q(inverse_kinematics(hand, self.spec).q, self.spec, "start")
                self.view.check_task_free(q, self.state.goal)
            except ValueError as exc:
                self.task_message.content = f"**refused**: {exc}"
                return
            self.state.start_q = q
            self.task_message.content = "start reachable"
            start = np.round(self._start_hand(), 4)
            if not np.allclose(np.asarray(self.start_input.value), start):  # dragged: the numbers follow
                self.start_input.value = tuple(start)
            self.view.start_gizmo.position = tuple(self._start_hand())
            self.update_motion()

    def update_motion(self) -> None:
        """Roll the chosen controller out on the current task and redraw everything that depends on it."""
        st = self.state
        if st.policy is None:
            return
        ev, q, hand = rollout(st.policy, Task(tuple(st.start_q), tuple(st.goal)), self.spec, scene=self.scene)
        st.q, st.hand, st.playing = q, hand, False
        touched = self.view.touching(q[-1]) if ev.collision is not None and ev.collision[0, 0] else None
        if touched:
            outcome = f"**collides** at step {len(q) - 1}: {touched}"
        elif bool(ev.success[0, 0]):
            outcome = "reached"
        else:
            outcome = f"**{miss_text('goal', float(ev.final_distance[0, 0]), ObjectiveConfig().goal_tolerance)}**"
        st.summary = (
            f"{len(q) - 1} steps ({(len(q) - 1) * self.spec.dt:.2f} s), {outcome}; this task: {fmt_objectives(ev.objectives[0])}"
        )
        self.view.start_marker.position = tuple(hand[0])
        self.time_slider.max = float(max(len(q) - 1, 1))
        self.view.draw_path(st.hand)
        self.curves.set_motion(st.q, st.hand, self.spec.dt)
        self.show_frame(0)

    def _slid(self) -> None:
        """The frame slider moved: show that frame; a value no slider gives (NaN, 1e308, 2.5) is put back."""
        v = float(self.time_slider.value)
        k = int(np.clip(v, 0, self.time_slider.max)) if np.isfinite(v) else self.state.frame
        if v != k:
            self.time_slider.value = float(k)  # runs this again, with k
            return
        if k != self.state.frame:  # show_frame moving the slider lands here too: that frame is drawn already
            self.show_frame(k, from_slider=True)

    def show_frame(self, k: int, from_slider: bool = False) -> None:
        with self.lock:
            st = self.state
            if st.q is None or st.hand is None:  # both or neither: update_motion sets them together
                return
            k = int(np.clip(k, 0, len(st.q) - 1))
            st.frame = k
            if not from_slider and self.time_slider.value != k:
                self.time_slider.value = float(k)
            self.view.draw_arm(st.q[k])
            self.curves.show(k)
            if not st.playing or k % TEXT_EVERY == 1 or k == len(st.q) - 1:
                self.motion_text.content = f"{st.summary}\n\nt = {k * self.spec.dt:.2f} s, hand {fmt_vec(st.hand[k])} m"

    def play(self) -> None:
        if self.state.q is not None and self.state.frame >= len(self.state.q) - 1:
            self.show_frame(0)
        self.state.playing = True

    def _play_loop(self) -> None:
        """A frame every control period on a clock, so a frame's own work does not stretch the wait for the next
        (a loop that slept dt after each frame fell behind by that work); while a motion plays, the 3-D view hides
        what is only for placing a task (`SceneView.playing`)."""
        due, was_playing = time.monotonic(), False
        while True:
            due += self.spec.dt
            time.sleep(max(0.0, due - time.monotonic()))
            if time.monotonic() - due > self.spec.dt:  # stalled (a busy machine): keep time from now on
                due = time.monotonic()
            with self.lock:
                st = self.state
                playing = st.playing and st.q is not None
                self.view.playing(playing)
                if was_playing and not playing and st.q is not None:  # paused: the text of the frame it stopped on
                    self.show_frame(st.frame)
                was_playing = playing
                if playing and st.q is not None:
                    if st.frame >= len(st.q) - 1:
                        st.playing = False
                    else:
                        self.show_frame(st.frame + 1)
