"""How fast the arm is drawn: ``env.render()`` in ``rgb_array`` mode, as Gymnasium's ``RecordVideo`` and the
report's animation call it.

    python bench/render.py              # 3 episodes of 100 steps, a frame each step
    python bench/render.py --quick      # 1 episode of 5 steps (for the tests)

The first frame of an episode's env builds the figure (axes, legend, artists); later frames move the arm, the
hand path, the start and the goal and draw again. Prints the first frame's time and the median time of the
later ones (a random policy; the drawing does not depend on the controller), and ends with
``first_frame_ms=<x> frame_ms=<x> frames_per_s=<x>``. Figures are measured, never asserted.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import tyro

import assistive_arm_gym  # noqa: F401 -- registers the env


@dataclass(frozen=True)
class RenderBench:
    """How fast ``env.render()`` draws the arm (``rgb_array``)."""

    episodes: int = 3
    """Episodes, each in a new env (so each has a first frame)."""
    steps: int = 100
    """Steps of each episode, a frame after each."""
    quick: bool = False
    """One episode of 5 steps."""


def main(cfg: RenderBench) -> None:
    episodes, steps = (1, 5) if cfg.quick else (cfg.episodes, cfg.steps)
    first, later = [], []
    rng = np.random.default_rng(0)
    for episode in range(episodes):
        env = gym.make("AssistiveArmReach-v0", render_mode="rgb_array")
        env.reset(seed=episode)
        t = time.perf_counter()
        frame = env.render()
        first.append(time.perf_counter() - t)
        for _ in range(steps):
            env.step(rng.uniform(-1, 1, 3))
            t = time.perf_counter()
            frame = env.render()
            later.append(time.perf_counter() - t)
        env.close()
    frame_ms, first_ms = 1000 * float(np.median(later)), 1000 * float(np.median(first))
    print(f"{episodes} episodes x {steps} frames of {frame.shape[1]} x {frame.shape[0]} px")
    print(f"first frame of an episode: {first_ms:.1f} ms (median); each later frame: {frame_ms:.1f} ms (median)")
    print(f"first_frame_ms={first_ms:.1f} frame_ms={frame_ms:.1f} frames_per_s={1000 / frame_ms:.1f}")


if __name__ == "__main__":
    main(tyro.cli(RenderBench))
