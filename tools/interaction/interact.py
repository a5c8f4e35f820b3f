"""A person guiding the simulated Torobo: the trained PV-RNN drives the robot in MuJoCo in real
time while a person drags a hand in MuJoCo's interactive viewer (double-click the hand to
select it, then Ctrl + right-drag: MuJoCo's perturbation, a spring from the hand to the mouse
that acts through `xfrc_applied`). The stack feels the person only through the joint torque
sensors, as it feels the scripted experimenter; the simulation's ground truth
(`tau_ext_true`) includes the drag.

The viewer shows w^i and a strip of the last `STRIP_STEPS` planner steps of KL (layer 1),
prediction error and excess torque; the keys 1, 2, 3 set w^i to 0.01, 0.05, 0.1 and [ / ]
halve / double it."""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

from torobo.build import build_loop
from torobo.controllers.recording.ticks import Tick
from torobo.controllers.runtime.loop import RunResult
from torobo.hal.mujoco import MujocoRobot
from torobo.tools.interaction.recording import recording
from torobo.tools.interaction.session import SessionSettings, load_session_model, session_planner

STRIP_STEPS = 100
"""Planner steps in the viewer's strip (10 s at the paper's 10 Hz)."""
W_KEYS = {ord("1"): 0.01, ord("2"): 0.05, ord("3"): 0.1}
"""GLFW key codes of the keys that set w^i, and the value each sets."""
HALVE, DOUBLE = ord("["), ord("]")


class MetaPriorKeys:
    """The planner with w^i set from another thread (the viewer's keys): a change is taken at
    the planner's next step, in the planner's own thread.

    Args:
        planner: a `PvrnnPlanner`; w: its w^i now (all layers).
    """

    def __init__(self, planner, w: float) -> None:
        self.planner, self.w = planner, w
        self._layers = len(planner.regression.model.cfg.layers)
        self._pending: float | None = None
        self._lock = threading.Lock()

    def key(self, keycode: int) -> None:
        """The viewer's key callback."""
        with self._lock:
            now = self._pending if self._pending is not None else self.w
            if keycode in W_KEYS:
                self._pending = W_KEYS[keycode]
            elif keycode in (HALVE, DOUBLE):
                self._pending = now * (0.5 if keycode == HALVE else 2.0)

    def reset(self, theta: np.ndarray) -> None:
        self.planner.reset(theta)

    def step(self, theta: np.ndarray) -> np.ndarray:
        with self._lock:
            pending, self._pending = self._pending, None
        if pending is not None:
            self.w = pending
            self.planner.set_meta_priors([pending] * self._layers)
        return self.planner.step(theta)

    def diagnostics(self) -> dict:
        return self.planner.diagnostics()

    def diagnostic_signals(self) -> dict:
        return self.planner.diagnostic_signals()


class Strip:
    """A loop hook keeping, per planner step, KL of layer 1 and the prediction error [nats]
    and the excess torque over the planner joints [N m] (the 2-norm of the estimate's mean
    over the step: the sensor noise averages out); drawn in the viewer's overlay when there
    is one.

    Args:
        keys: the planner (for w^i); planner_idx: the planner joints in config order;
        viewer: the viewer's handle, or None.
    """

    signals: Sequence = ()

    def __init__(self, keys: MetaPriorKeys, planner_idx: Sequence[int], viewer=None) -> None:
        self.keys, self.viewer, self.idx = keys, viewer, list(planner_idx)
        self.stop: Callable[[], None] | None = None  # ends the run when the viewer is closed
        self._sum, self._ticks = np.zeros(len(self.idx)), 0
        self.rows: dict[str, deque] = {
            name: deque(maxlen=STRIP_STEPS)
            for name in ("kl_layer1", "prediction_error", "excess_torque")
        }

    def __call__(self, tick: Tick) -> None:
        self._sum += tick.excess.raw[self.idx]
        self._ticks += 1
        step = tick.planner_step
        if step is None or not step.diagnostics:
            return
        self.rows["kl_layer1"].append(float(step.diagnostics["kl_layer1"]))
        self.rows["prediction_error"].append(float(step.diagnostics["prediction_error"]))
        self.rows["excess_torque"].append(float(np.linalg.norm(self._sum / self._ticks)))
        self._sum[:], self._ticks = 0.0, 0
        if self.viewer is None:
            return
        if self.viewer.is_running():
            self._draw()
        elif self.stop is not None:
            self.stop()

    def _draw(self) -> None:
        last = {k: v[-1] for k, v in self.rows.items()}
        left = "w^i\nKL layer 1\nprediction error\n|excess torque|"
        right = (
            f"{self.keys.w:g}  (keys 1 2 3, [ ])\n{last['kl_layer1']:.3f} nats\n"
            f"{last['prediction_error']:.4f} nats\n{last['excess_torque']:.2f} N m"
        )
        self.viewer.set_texts((None, mujoco.mjtGridPos.mjGRID_TOPLEFT, left, right))
        port = self.viewer.viewport
        if port is None:
            return
        width, height = port.width // 4, port.height // 5
        figures = []
        for i, (name, unit) in enumerate(
            (("kl_layer1", "nats"), ("prediction_error", "nats"), ("excess_torque", "N m"))
        ):
            rect = mujoco.MjrRect(port.width - width, i * height, width, height)
            figures.append((rect, _figure(f"{name} [{unit}]", self.rows[name])))
        self.viewer.set_figures(figures)


def _aim(viewer, model: mujoco.MjModel, data: mujoco.MjData, camera: str = "front_right") -> None:
    """Point the viewer's free camera as the model's `camera` looks (the demo video's view),
    at a point 2.25 m ahead (the hands); the person can still turn it with the mouse."""
    cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if cid < 0:
        return
    ahead = -data.cam_xmat[cid].reshape(3, 3)[:, 2]  # a camera looks along its -z
    with viewer.lock():
        viewer.cam.lookat[:] = data.cam_xpos[cid] + 2.25 * ahead
        viewer.cam.distance = 2.25
        viewer.cam.azimuth = float(np.degrees(np.arctan2(ahead[1], ahead[0])))
        viewer.cam.elevation = float(np.degrees(np.arcsin(ahead[2])))


def _figure(title: str, values: Sequence[float]) -> mujoco.MjvFigure:
    fig = mujoco.MjvFigure()
    mujoco.mjv_defaultFigure(fig)
    fig.title = title
    fig.flg_extend = 1
    fig.linepnt[0] = len(values)
    for k, v in enumerate(values):
        fig.linedata[0][2 * k : 2 * k + 2] = (k - len(values) + 1, v)
    return fig


@dataclass
class Interaction:
    """How an interactive run went: the loop's result, where it is recorded, the strip."""

    run: RunResult
    folder: Path
    strip: Strip


def interact(
    settings: SessionSettings,
    duration: float,
    folder: str | Path,
    *,
    realtime: bool = True,
    viewer: bool = True,
    extra_hooks: Callable[[MujocoRobot], list] | None = None,
    progress=None,
) -> Interaction:
    """Run the PV-RNN of `settings` on the simulated robot for `duration` [s of robot time]
    with no scripted experimenter, recorded in `folder`: in real time in the viewer for a
    person (`realtime`, `viewer`), or lockstep and headless, e.g. with a perturbation from
    `extra_hooks(robot)` standing in for the person's drag."""
    folder = Path(folder)
    settings = replace(
        settings,
        overrides={
            **settings.overrides,
            "backend.mujoco.pacing": "realtime" if realtime else "lockstep",
        },
    )
    config = settings.robot_config()
    model, _ = load_session_model(settings.model, config)
    keys = MetaPriorKeys(session_planner(settings, model, config), settings.w)
    robot = MujocoRobot(config)
    robot.connect()
    try:
        handle = robot.open_viewer(keys.key) if viewer else None
        if handle is not None:
            _aim(handle, robot.model, robot.data)
        idx = [config.joint_names.index(j) for j in config.planner_joints]
        strip = Strip(keys, idx, handle)
        loop = build_loop(
            config,
            robot,
            keys,
            folder=folder,
            mode="realtime" if realtime else "lockstep",
            hooks=[strip, *(extra_hooks(robot) if extra_hooks else [])],
            recording=recording(settings.record, tuple(config.planner_joints)),
            metadata={"planner": "pvrnn", "interact": settings.as_dict()},
        )
        strip.stop = loop.request_stop
        result = loop.run(duration, progress=progress)
    finally:
        robot.close()
    return Interaction(result, folder, strip)


class Drag:
    """A loop hook that drags a body as MuJoCo's viewer does while a person Ctrl + right-drags
    it: a perturbation of the selected body (`MjvPerturb`, translation) whose spring MuJoCo
    turns into `xfrc_applied` (`mjv_applyPerturbForce`), set every tick from `start` [s] for
    `duration` [s] of robot time.

    Args:
        robot: the simulated robot; site: the point grabbed (a site of the model, e.g. a hand);
        offset: where the mouse pulls it to, from where it was grabbed [m, world frame].
    """

    signals: Sequence = ()

    def __init__(
        self, robot: MujocoRobot, site: str, offset: Sequence[float], start: float, duration: float
    ) -> None:
        model, self.data = robot.model, robot.data
        self.model = model
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        self.body = int(model.site_bodyid[sid])
        self.sid, self.offset = sid, np.asarray(offset, dtype=float)
        self.start, self.end = start, start + duration
        self.perturb = mujoco.MjvPerturb()
        mujoco.mjv_defaultPerturb(self.perturb)

    def grab(self) -> None:
        """Select the body at the site, as a double-click in the viewer does."""
        d, p, b = self.data, self.perturb, self.body
        p.select = b
        p.localpos[:] = d.xmat[b].reshape(3, 3).T @ (d.site_xpos[self.sid] - d.xpos[b])
        p.localmass = float(self.model.body_subtreemass[b])
        p.refselpos[:] = d.site_xpos[self.sid] + self.offset

    def __call__(self, tick: Tick) -> None:
        t = float(self.data.time)
        if self.start <= t < self.end:
            if not self.perturb.active:
                self.grab()
                self.perturb.active = int(mujoco.mjtPertBit.mjPERT_TRANSLATE)
            self.data.xfrc_applied[self.body] = 0.0
            mujoco.mjv_applyPerturbForce(self.model, self.data, self.perturb)
        elif self.perturb.active:
            self.perturb.active = 0
            self.data.xfrc_applied[self.body] = 0.0
