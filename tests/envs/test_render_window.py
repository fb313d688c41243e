"""render_mode="human" opens a real window: an X server (Xvfb) and matplotlib's Tk backend."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

SHOW = r"""
import matplotlib
matplotlib.use("TkAgg")
import numpy as np, gymnasium as gym
import assistive_arm_gym

env = gym.make("AssistiveArmReach-v0", render_mode="human")
env.reset(seed=0, options={"task": "P1"})
for _ in range(5):
    env.step(np.array([0.5, 0.5, -0.5]))
fig = env.unwrapped._renderer.fig
win = fig.canvas.manager.window
win.update()
buf = np.asarray(fig.canvas.buffer_rgba())[..., :3]
drawn = float((buf < 200).any(axis=-1).mean())
print(type(fig.canvas).__name__, win.winfo_ismapped(), win.winfo_width(), win.winfo_height(), round(drawn, 4))
env.close()
"""


@pytest.fixture(scope="module")
def display():
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("Xvfb is not installed (.ci/run installs it: apt-get install xvfb)")
    number = 50 + os.getpid() % 200
    proc = subprocess.Popen(
        [xvfb, f":{number}", "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    sock = Path(f"/tmp/.X11-unix/X{number}")
    deadline = time.time() + 20
    while not sock.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    if not sock.exists():
        proc.kill()
        pytest.fail("Xvfb did not start")
    yield f":{number}"
    proc.terminate()
    proc.wait(timeout=10)


def test_human_render_shows_the_arm_in_a_window(display):
    env = dict(os.environ, DISPLAY=display)
    env.pop("MPLBACKEND", None)
    proc = subprocess.run([sys.executable, "-c", SHOW], capture_output=True, text=True, cwd=ROOT, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    canvas, mapped, width, height, drawn = proc.stdout.split()
    assert canvas == "FigureCanvasTkAgg"
    assert mapped == "1" and int(width) >= 300 and int(height) >= 300
    assert float(drawn) > 0.01  # axes, arm, path and goal are on the canvas, not a blank window


def test_human_render_without_a_display_says_what_to_do():
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    env["MPLBACKEND"] = "Agg"
    code = (
        "import gymnasium as gym, assistive_arm_gym\ne = gym.make('AssistiveArmReach-v0', render_mode='human')\ne.reset(seed=0)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=env, timeout=120)
    assert proc.returncode != 0 and "needs a display" in proc.stderr and "rgb_array" in proc.stderr
