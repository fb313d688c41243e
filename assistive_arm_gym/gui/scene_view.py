"""The GUI's 3-D view: the arm (red where a pose touches a box), the scene's boxes, the workspace, start, goal
and the hand's path; and the checks a task gets in a scene (the env's own: :func:`~assistive_arm_gym.sim.scene.check_free`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from assistive_arm_gym.sim.arm import ArmSpec, joint_frames
from assistive_arm_gym.sim.scene import Scene, check_free, nearest

__all__ = ["SceneView", "BLUE", "GREEN", "GREY", "RED", "LINK"]

GREEN, RED, GREY, BLUE = (40, 160, 70), (220, 40, 40), (150, 150, 150), (40, 90, 200)
LINK, JOINT = (60, 60, 60), (240, 160, 40)
BOX_COLOUR = (200, 190, 170)


class SceneView:
    """The arm's 3-D view on a ``viser.ViserServer``: built once, then poses and paths are drawn into it."""

    def __init__(self, server, spec: ArmSpec, scene: Scene | None, goal: np.ndarray):
        self.server, self.spec = server, spec
        self.scene = scene
        """The boxes the arm must not touch (``--scene`` or the run's own), or ``None``: free space."""
        self.box_handles: dict[str, Any] = {}
        self.links: Any = None
        """The arm's links as last drawn (their colour says whether the pose touches a box)."""
        sc = server.scene
        sc.set_up_direction("+z")
        server.initial_camera.position = (1.1, -1.5, 0.5)
        server.initial_camera.look_at = (0.15, -0.35, -0.5)
        sc.add_grid("/ground", width=1.5, height=1.5, position=(0.0, 0.0, -0.9))
        if scene is None:  # the body for scale: a torso beside the shoulder (not an obstacle)
            sc.add_box("/body", dimensions=(0.25, 0.35, 0.6), color=BOX_COLOUR, position=(-0.2, -0.1, -0.3), opacity=0.5)
        else:
            for box in scene.boxes:
                half_yaw = 0.5 * box.yaw
                self.box_handles[box.name] = sc.add_box(
                    f"/scene/{box.name}",
                    dimensions=box.size,
                    color=BOX_COLOUR,
                    position=box.center,
                    wxyz=(float(np.cos(half_yaw)), 0.0, 0.0, float(np.sin(half_yaw))),
                    opacity=0.6,
                )
        sc.add_icosphere("/workspace", radius=spec.reach, color=(120, 160, 220), opacity=0.08, position=tuple(spec.shoulder))
        self.start_marker = sc.add_icosphere("/start", radius=0.02, color=BLUE, position=(0.0, 0.0, 0.0))
        self.goal_marker = sc.add_icosphere("/goal_marker", radius=0.025, color=GREEN, position=tuple(goal))
        self.goal_gizmo = sc.add_transform_controls(
            "/goal", scale=0.25, disable_rotations=True, depth_test=False, position=tuple(goal)
        )

    def touching(self, q: np.ndarray) -> str | None:
        """What the pose ``q`` (3,) touches, as a line (``"the lower_arm is 4.0 mm into box 'table'"``), or ``None``."""
        if self.scene is None:
            return None
        clear, part, box = nearest(q, self.spec, self.scene)
        return f"the {part} is {-clear * 1000:.1f} mm into box {box!r}" if clear <= 0 else None

    def check_task_free(self, start_q: np.ndarray, goal: np.ndarray) -> None:
        """``ValueError`` (the env's message) if the start pose or the goal touches the scene."""
        if self.scene is not None:
            check_free(start_q, goal, self.spec, self.scene)

    def draw_arm(self, q: np.ndarray) -> None:
        """Draw the arm at the pose ``q`` (3,), red if it touches a box (with a wrist: its tool to the tip too)."""
        frames = joint_frames(q, self.spec)
        pts = np.vstack([np.zeros(3), self.spec.shoulder, *(frames[i, :3, 3] for i in range(1, len(frames)))])
        segs = np.stack([pts[:-1], pts[1:]], axis=1)
        hit = self.touching(q) is not None
        self.links = self.server.scene.add_line_segments("/arm/links", segs, colors=RED if hit else LINK, thickness=0.025)
        for i, p in enumerate(pts[1:]):
            self.server.scene.add_icosphere(
                f"/arm/joint{i}", radius=0.03 if i < 2 else 0.022, color=RED if hit else JOINT, position=tuple(p)
            )

    def draw_path(self, hand: np.ndarray | None) -> None:
        """Draw the hand's path ``hand`` (T, 3) (nothing for fewer than two points)."""
        if hand is None or len(hand) < 2:
            return
        segs = np.stack([hand[:-1], hand[1:]], axis=1)
        self.server.scene.add_line_segments("/path", segs, colors=BLUE, thickness=0.006)
