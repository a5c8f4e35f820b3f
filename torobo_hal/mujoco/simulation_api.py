"""The simulation-only surface of a MuJoCo robot: the true state, perturbations and their
ground truth, the viewer and rendered frames.

Kept apart from the robot interface (`MujocoRobot` combines the two) because the stack above
the HAL must never use it: it does not exist on the real robot. Its state is set at connect
(`_attach`) by the robot, which steps the simulation; this class only reads and perturbs it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from torobo.hal.errors import LifecycleError, SimulationRequestError
from torobo.hal.mujoco.joint_map import JointMap
from torobo.hal.mujoco.perturbation import (
    AppliedWrench,
    JointTorque,
    Perturbation,
    Perturbations,
    WrenchHook,
    constant,
    named_wrench,
)
from torobo.hal.mujoco.render import FrameRenderer, Marker
from torobo.hal.mujoco.viewer_sync import ViewerSync
from torobo.hal.robot import JointState

DEFAULT_CAMERA = "front_right"


class SimulationApi:
    """What sim-side code (the experimenter, tests, rendering) may do with a simulated robot;
    mixed into `MujocoRobot`, which gives `joint_names`."""

    joint_names: tuple[str, ...]

    def _detached(self) -> None:
        """Not connected: no simulation yet, no viewer."""
        self._model: mujoco.MjModel | None = None
        self._data: mujoco.MjData | None = None
        self._viewer = ViewerSync()

    def _attach(self, model: mujoco.MjModel, data: mujoco.MjData, joints: JointMap) -> None:
        """The simulation just loaded (at connect)."""
        self._model, self._data, self._joints = model, data, joints
        self._perturbations = Perturbations(model, data)
        self._frames = FrameRenderer(model)

    def _close_views(self) -> None:
        self._frames.close()
        self._viewer.close()

    # -- simulation-only API ---------------------------------------------------------------
    @property
    def model(self) -> mujoco.MjModel:
        """The MuJoCo model, for sim-side code (experimenter, tests, rendering). Read it, do not
        change it (the backend owns the actuator parameters). The stack above the HAL must not
        use it: it does not exist on the real robot."""
        self._require_connected("model")
        return self._model

    @property
    def data(self) -> mujoco.MjData:
        """The MuJoCo data (the true simulation state), for sim-side code; read only. Apply
        forces through the perturbation methods, never by writing into it."""
        self._require_connected("data")
        return self._data

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        self._require_connected("time")
        return float(self._data.time)

    def true_state(self) -> JointState:
        """The noise-free joint state (ground truth; config order)."""
        self._require_connected("true_state")
        return frozen_state(float(self._data.time), *(a.copy() for a in self._true_arrays()))

    def apply_joint_torque(
        self, joint: str, torque: float, duration: float = math.inf, start: float | None = None
    ) -> Perturbation:
        """Push on `joint` with `torque` [N m] (positive along the joint axis) for `duration`
        [s] from sim time `start` [s] (default: now). Returns a handle for
        `remove_perturbation`."""
        self._require_connected("apply_joint_torque")
        if joint not in self.joint_names:
            raise SimulationRequestError(
                f"no joint `{joint}` in the robot config (joints: {', '.join(self.joint_names)})"
            )
        dof = int(self._joints.dadr[self.joint_names.index(joint)])
        return self._perturbations.add(
            JointTorque(joint, dof, torque, self._start(start), duration)
        )

    def apply_wrench(
        self,
        force: np.ndarray,
        torque: np.ndarray | None = None,
        *,
        site: str | None = None,
        body: str | None = None,
        duration: float = math.inf,
        start: float | None = None,
    ) -> Perturbation:
        """Apply a constant world-frame `force` [N] (and `torque` [N m]) at a site's position or
        a body's centre of mass (give exactly one of `site`, `body`) for `duration` [s] from
        sim time `start` [s] (default: now)."""
        return self.add_wrench_hook(
            constant(force, torque), site=site, body=body, duration=duration, start=start
        )

    def add_wrench_hook(
        self,
        hook: WrenchHook,
        *,
        site: str | None = None,
        body: str | None = None,
        duration: float = math.inf,
        start: float | None = None,
    ) -> Perturbation:
        """Apply the wrench `hook(model, data)` returns, evaluated every physics step, at a
        site's position or a body's centre of mass (exactly one of `site`, `body`), for
        `duration` [s] from sim time `start` [s] (default: now). See `WrenchHook`."""
        self._require_connected("add_wrench_hook")
        wrench = named_wrench(
            self._model, hook, site=site, body=body, start=self._start(start), duration=duration
        )
        return self._perturbations.add(wrench)

    def add_perturbation(self, perturbation: Perturbation) -> Perturbation:
        """Apply a perturbation of the caller's own making every physics step of its window
        (e.g. the experimenter's compiled grip of both hands). Returns it as the handle."""
        self._require_connected("add_perturbation")
        return self._perturbations.add(perturbation)

    def remove_perturbation(self, perturbation: Perturbation) -> None:
        """End a perturbation now (no error if it already ended)."""
        self._perturbations.remove(perturbation)

    def clear_perturbations(self) -> None:
        """End all perturbations now."""
        self._perturbations.clear()

    @property
    def perturbations(self) -> tuple[Perturbation, ...]:
        """Perturbations not yet ended (including those starting later)."""
        return self._perturbations.active

    def open_viewer(self, key_callback=None):
        """Open MuJoCo's interactive viewer now (as `backend.mujoco.viewer: true` does at
        connect), `key_callback(keycode)` getting its keys; returns its handle, or None where
        there is no display. A perturbation dragged in it acts through `xfrc_applied` and is
        part of `external_torque`."""
        self._require_connected("open_viewer")
        return self._viewer.open(self._model, self._data, key_callback)

    @property
    def external_torque(self) -> np.ndarray:
        """Ground truth: the joint-space external torque [N m] that acted during the last
        physics step, config order, positive along each joint axis (joint torques plus J^T of
        every applied wrench, as MuJoCo mapped them). Contacts are not included."""
        self._require_connected("external_torque")
        return self._perturbations.qfrc.take(self._joints.dadr)  # a new array

    @property
    def applied_wrenches(self) -> tuple[AppliedWrench, ...]:
        """Ground truth: the wrenches that acted during the last physics step."""
        self._require_connected("applied_wrenches")
        return self._perturbations.wrenches

    def render(
        self,
        width: int = 640,
        height: int = 480,
        camera: str | int = DEFAULT_CAMERA,
        markers: Sequence[Marker] = (),
    ) -> np.ndarray:
        """An RGB frame of the current state, uint8 of shape (height, width, 3), from a camera
        of the model (`front_right` by default; -1: MuJoCo's free camera), with `markers`
        (shapes drawn in the frame only). Raises RenderingUnavailableError where there is no
        OpenGL, with how to get it."""
        self._require_connected("render")
        return self._frames.render(self._data, width, height, camera, markers)

    def _start(self, start: float | None) -> float:
        return float(self._data.time) if start is None else float(start)

    def _true_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d, joints = self._data, self._joints
        return d.qpos[joints.qadr], d.qvel[joints.dadr], d.qfrc_actuator[joints.dadr]

    def _require_connected(self, what: str) -> None:
        if self._data is None:
            raise LifecycleError(f"{what} needs a connected robot; call connect() first")


def frozen_state(t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> JointState:
    """A JointState whose arrays cannot be changed by the caller (it may be read twice)."""
    for a in (q, dq, tau):
        a.flags.writeable = False
    return JointState(t, q, dq, tau)
