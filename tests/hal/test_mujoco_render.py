"""Offscreen frames of the simulated robot, and the message where OpenGL is missing."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from torobo.config import load_robot_config
from torobo.configs import DEFAULT_ROBOT
from torobo.hal import RenderingUnavailableError
from torobo.hal.mujoco import MujocoRobot

ROOT = Path(__file__).resolve().parents[2]


def test_render_gives_a_frame_of_the_robot():
    """render() returns an HxWx3 uint8 frame that is not blank (skipped where GL is missing)."""
    robot = MujocoRobot(load_robot_config(DEFAULT_ROBOT))
    robot.connect()
    try:
        frame = robot.render(width=160, height=120)
    except RenderingUnavailableError as exc:
        pytest.skip(str(exc))
    finally:
        robot.close()
    assert frame.shape == (120, 160, 3)
    assert frame.dtype == np.uint8
    assert frame.std() > 10  # robot, floor and sky: not one flat colour
    with pytest.raises(ValueError, match="no camera `top`"):
        robot.render(camera="top")
    with pytest.raises(ValueError, match="within the model's offscreen buffer 1280x720"):
        robot.render(width=4000, height=100)


SCRIPT = """
from torobo.configs import DEFAULT_ROBOT
from torobo.hal import RenderingUnavailableError
from torobo.config import load_robot_config
from torobo.hal.mujoco import MujocoRobot
r = MujocoRobot(load_robot_config(DEFAULT_ROBOT))
r.connect()
try:
    f = r.render(160, 120)
    print("frame", f.shape, f.dtype, f.std() > 10)
except RenderingUnavailableError as exc:
    print("unavailable", exc)
r.close()
"""


def render_in_fresh_python(gl: str) -> str:
    """Render one frame in a new Python with MUJOCO_GL=gl and no display; its stdout."""
    hidden = ("DISPLAY", "WAYLAND_DISPLAY", "PYOPENGL_PLATFORM")
    env = {k: v for k, v in os.environ.items() if k not in hidden}
    env["MUJOCO_GL"] = gl
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_render_with_osmesa_cpu_fallback():
    """MUJOCO_GL=osmesa (CPU) renders the same kind of frame (skipped without libOSMesa)."""
    out = render_in_fresh_python("osmesa")
    if out.startswith("unavailable"):
        pytest.skip(out)
    assert out == "frame (120, 160, 3) uint8 True"


@pytest.mark.parametrize("gl", ["disable", "glfw"])
def test_render_without_gl_says_how_to_get_it(gl):
    """With no usable OpenGL (MUJOCO_GL=disable, or glfw without a display), render() raises
    RenderingUnavailableError whose message names MUJOCO_GL=egl and the osmesa fallback."""
    out = render_in_fresh_python(gl)
    assert out.startswith(
        f"unavailable offscreen rendering needs OpenGL, which is not available here "
        f"(MUJOCO_GL='{gl}'"
    )
    assert "set MUJOCO_GL=egl" in out
    assert "MUJOCO_GL=osmesa" in out
    assert "libosmesa6" in out
