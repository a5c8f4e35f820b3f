"""Offscreen rendering of the simulation to RGB frames, and the optional interactive viewer.

Offscreen rendering needs an OpenGL context, chosen by the `MUJOCO_GL` environment variable
before Python imports MuJoCo: `egl` (GPU or Mesa's EGL, headless), `osmesa` (CPU only: Debian
`libosmesa6` and `pip install pyopengl`; slower), or `glfw` (needs a display). Where none works,
`render()` raises `RenderingUnavailableError` saying so.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from torobo.hal.errors import RenderingUnavailableError, SimulationRequestError

log = logging.getLogger(__name__)

HOW_TO_GET_GL = (
    "set MUJOCO_GL=egl before starting Python (headless GPU or Mesa EGL; Debian: apt install "
    "libegl1 libgl1-mesa-dri), or MUJOCO_GL=osmesa for CPU-only rendering (Debian: apt install "
    "libosmesa6; pip install pyopengl)"
)


@dataclass(frozen=True)
class Marker:
    """A shape drawn into rendered frames only, never part of the simulation (e.g. a simulated
    person's hands and the forces they apply).

    Args:
        kind: `sphere` (centre `start`, radius `size`) or `arrow` (from `start` to `end`,
            shaft width `size`).
        start, end: world positions [m].
        size: radius or width [m].
        rgba: colour and opacity in [0, 1].
    """

    kind: str
    start: Sequence[float]
    end: Sequence[float] | None = None
    size: float = 0.03
    rgba: Sequence[float] = (1.0, 0.5, 0.1, 0.6)


class FrameRenderer:
    """Renders frames of one model; keeps one MuJoCo renderer per frame size.

    Args:
        model: the MuJoCo model.
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        self._model = model
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}

    def render(
        self,
        data: mujoco.MjData,
        width: int,
        height: int,
        camera: str | int,
        markers: Sequence[Marker] = (),
    ) -> np.ndarray:
        """One RGB frame, uint8 of shape (height, width, 3), seen from `camera` (a camera name
        of the model, or -1 for MuJoCo's default free camera), with `markers` drawn in."""
        if (
            isinstance(camera, str)
            and mujoco.mj_name2id(self._model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0
        ):
            raise SimulationRequestError(f"no camera `{camera}` in the model")
        renderer = self._renderer(width, height)
        renderer.update_scene(data, camera=camera)
        for marker in markers:
            _draw(renderer.scene, marker)
        return renderer.render()

    def _renderer(self, width: int, height: int) -> mujoco.Renderer:
        key = (int(width), int(height))
        if key in self._renderers:
            return self._renderers[key]
        vis = self._model.vis.global_
        if not (0 < width <= vis.offwidth and 0 < height <= vis.offheight):
            raise SimulationRequestError(
                f"frame size {width}x{height} must be within the model's offscreen buffer "
                f"{vis.offwidth}x{vis.offheight} (<visual><global offwidth=.. offheight=..>)"
            )
        try:
            renderer = mujoco.Renderer(self._model, height=key[1], width=key[0])
        except Exception as exc:  # MuJoCo raises AttributeError, ImportError or FatalError
            gl = os.environ.get("MUJOCO_GL", "")
            raise RenderingUnavailableError(
                f"offscreen rendering needs OpenGL, which is not available here "
                f"(MUJOCO_GL={gl!r}; {type(exc).__name__}: {exc}). To get it, {HOW_TO_GET_GL}."
            ) from None
        self._renderers[key] = renderer
        return renderer

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()


def _draw(scene: mujoco.MjvScene, marker: Marker) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    geom = scene.geoms[scene.ngeom]
    rgba = np.asarray(marker.rgba, dtype=np.float32)
    start = np.asarray(marker.start, dtype=float)
    if marker.kind == "sphere":
        size = np.array([marker.size, 0.0, 0.0])
        mujoco.mjv_initGeom(
            geom, mujoco.mjtGeom.mjGEOM_SPHERE, size, start, np.eye(3).ravel(), rgba
        )
    elif marker.kind == "arrow":
        mujoco.mjv_initGeom(
            geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), start, np.eye(3).ravel(), rgba
        )
        mujoco.mjv_connector(
            geom,
            mujoco.mjtGeom.mjGEOM_ARROW,
            marker.size,
            start,
            np.asarray(marker.end, dtype=float),
        )
    else:
        raise SimulationRequestError(f"marker kind `{marker.kind}`: use sphere or arrow")
    scene.ngeom += 1


def has_display() -> bool:
    """Whether an interactive window can be opened (X11 or Wayland on Linux)."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def open_viewer(model: mujoco.MjModel, data: mujoco.MjData, key_callback=None):
    """Open MuJoCo's passive viewer on the simulation (`key_callback(keycode)` gets the keys
    pressed in it), or log a warning and return None when there is no display (the simulation
    runs on without it)."""
    if not has_display():
        log.warning(
            "backend.mujoco.viewer is true but there is no display (DISPLAY/WAYLAND_DISPLAY "
            "unset): running without the viewer; use render() for frames"
        )
        return None
    import mujoco.viewer  # deferred: pulls in GLFW

    try:
        return mujoco.viewer.launch_passive(
            model, data, key_callback=key_callback, show_left_ui=False, show_right_ui=False
        )
    except Exception as exc:  # a display that does not accept a GL window
        log.warning(
            "could not open the MuJoCo viewer (%s: %s): running without it", type(exc).__name__, exc
        )
        return None
