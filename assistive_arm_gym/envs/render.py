"""Drawing the arm in 3-D with matplotlib (headless with Agg, or a window for ``"human"``)."""

from __future__ import annotations

import numpy as np

from assistive_arm_gym.sim.arm import ArmSpec, joint_frames
from assistive_arm_gym.sim.tasks import Workspace

__all__ = ["ArmRenderer", "arm_points", "draw_arm", "setup_axes"]


def arm_points(q: np.ndarray, spec: ArmSpec) -> np.ndarray:
    """Base, shoulder pitch axis, elbow and hand positions (4, 3), m, for drawing."""
    frames = joint_frames(np.asarray(q, dtype=np.float64), spec)
    return np.vstack([np.zeros(3), frames[:, :3, 3]])


def draw_arm(ax, q, spec: ArmSpec, color="tab:blue", alpha=1.0, label=None):
    """The arm at ``q`` on 3-D axes ``ax``: its links and joints as one line (returned)."""
    pts = arm_points(q, spec)
    return ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], "-o", color=color, alpha=alpha, lw=3, ms=4, label=label)[0]


def setup_axes(ax, spec: ArmSpec) -> None:
    """Axes that hold the arm's reach below its shoulder and its whole task workspace: an arm that stands on a desk
    (the SO-101, the desktop arm) works above its shoulder, where a fixed top at z = 0.15 m cut its hand off."""
    r, ws = spec.reach + 0.05, Workspace.for_arm(spec)
    ax.set_xlim(-0.15, max(r, ws.x_range[1] + 0.05))
    ax.set_ylim(min(-r / 2, ws.y_range[0] - 0.05), max(r, ws.y_range[1] + 0.05))
    ax.set_zlim(spec.shoulder[2] - r, max(0.15, ws.z_range[1] + 0.05))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")


class ArmRenderer:
    """Keeps one figure and redraws the arm, its hand path and the goal on each call. The axes, the legend and
    the artists are made on the first call; later calls move the artists' data and draw again: the same
    pixels as building the picture anew, in about 60 % of the time (the axes' layout is not redone)."""

    def __init__(self, spec: ArmSpec, human: bool = False, size_px: int = 480):
        import matplotlib

        if not human:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self.fig = Figure(figsize=(size_px / 100, size_px / 100), dpi=100)
            FigureCanvasAgg(self.fig)
        else:
            import matplotlib.pyplot as plt

            if matplotlib.get_backend().lower() == "agg":
                raise RuntimeError("render_mode='human' needs a display; use render_mode='rgb_array' on a headless machine")
            plt.ion()
            self.fig = plt.figure(figsize=(size_px / 100, size_px / 100), dpi=100)
        self.human = human
        self.spec = spec
        self.ax = self.fig.add_subplot(projection="3d")
        self._artists: tuple | None = None  # the arm, hand path, start and goal, once drawn

    def draw(self, q, goal, path):
        arm = arm_points(q, self.spec)
        path = np.asarray(path, dtype=float).reshape(-1, 3)
        goal = np.asarray(goal, dtype=float).reshape(3)
        if self._artists is None:
            ax = self.ax
            setup_axes(ax, self.spec)
            arm_line = draw_arm(ax, q, self.spec)
            (path_line,) = ax.plot(*path.T, color="tab:orange", lw=1.5, label="hand path")
            start = ax.scatter(*path[0], color="tab:green", s=30, label="start")
            target = ax.scatter(*goal, color="tab:red", marker="*", s=80, label="goal")
            ax.legend(loc="upper left", fontsize=7)
            self._artists = (arm_line, path_line, start, target)
        else:
            arm_line, path_line, start, target = self._artists
            arm_line.set_data_3d(*arm.T)
            path_line.set_data_3d(*path.T)
            for points, xyz in ((start, path[0]), (target, goal)):
                points.set_offsets(xyz[None, :2])
                points.set_3d_properties(xyz[2:], "z")
        self.fig.canvas.draw()
        if self.human:
            import matplotlib.pyplot as plt

            plt.pause(0.001)
            return None
        buf = np.asarray(self.fig.canvas.buffer_rgba())  # type: ignore[attr-defined]  # an Agg canvas
        return buf[..., :3].copy()

    def close(self):
        if self.human:
            import matplotlib.pyplot as plt

            plt.close(self.fig)
