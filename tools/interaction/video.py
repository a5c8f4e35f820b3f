"""A short video of a session: offscreen frames of the robot with the simulated experimenter's
hands (orange spheres while gripping) and the forces they apply (red arrows)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from torobo.controllers.recording.ticks import Tick
from torobo.hal.mujoco import Experimenter, Marker, MujocoRobot

FORCE_SCALE = 0.01  # arrow length per force [m/N]: the 40 N limit draws 0.4 m


class VideoRecorder:
    """A control-loop hook that renders a frame every `every` ticks between planner steps
    `start` and `stop`, and writes them as an MP4 (imageio with ffmpeg) on `save`.

    Args:
        robot, experimenter: the simulation to film.
        control_rate_hz, planner_every: the loop's rate [Hz] and ticks per planner step.
        fps: frames per second of the video (at real-time speed).
        size: frame width and height [px].
        start, stop: first and last planner step filmed.
    """

    signals = ()

    def __init__(
        self,
        robot: MujocoRobot,
        experimenter: Experimenter,
        *,
        control_rate_hz: float,
        planner_every: int,
        fps: int = 10,
        size: tuple[int, int] = (480, 360),
        start: int = 0,
        stop: int | None = None,
    ) -> None:
        self.robot, self.experimenter = robot, experimenter
        self.every = max(1, round(control_rate_hz / fps))
        self.fps, self.size = fps, size
        self.first_tick = start * planner_every
        self.last_tick = None if stop is None else stop * planner_every
        self.frames: list[np.ndarray] = []
        robot.render(*size)  # fail now, before the run, where there is no OpenGL
        t0 = time.perf_counter()
        robot.render(*size)
        self.frame_s = time.perf_counter() - t0  # wall time of one frame [s], measured
        self.render_s = 0.0  # wall time spent rendering the run's frames [s]
        self._planner_every = planner_every

    def __call__(self, tick: Tick) -> None:
        if tick.index < self.first_tick or tick.index % self.every:
            return
        if self.last_tick is not None and tick.index > self.last_tick:
            return
        t0 = time.perf_counter()
        self.frames.append(self.robot.render(*self.size, markers=self._markers()))
        self.render_s += time.perf_counter() - t0

    def frames_in(self, steps: int) -> int:
        """How many frames a run of `steps` planner steps gives."""
        last = steps * self._planner_every if self.last_tick is None else self.last_tick
        return len(range(self.first_tick, last, self.every))

    def _markers(self) -> list[Marker]:
        e = self.experimenter
        if e.grip == 0.0:
            return []
        out = []
        for anchor, hand, force in zip(e.anchors, e.hands, e.forces, strict=True):
            out.append(Marker("sphere", anchor, size=0.035, rgba=(1.0, 0.55, 0.1, 0.7)))
            if np.linalg.norm(force) > 0.5:
                out.append(
                    Marker(
                        "arrow",
                        hand,
                        hand + FORCE_SCALE * force,
                        size=0.012,
                        rgba=(0.9, 0.1, 0.1, 0.9),
                    )
                )
        return out

    def save(self, path: Path) -> Path:
        """Write the frames as an MP4 video (H.264 by imageio's ffmpeg)."""
        import imageio.v2 as imageio

        path.parent.mkdir(parents=True, exist_ok=True)
        # imageio's stub asks for a list of ArrayLike where a list of arrays is one
        imageio.mimsave(path, self.frames, fps=self.fps, macro_block_size=8)  # type: ignore[arg-type]
        return path
