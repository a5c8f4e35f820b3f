"""The robot simulated in MuJoCo behind the HAL interface.

Semantics (docs/hal.md has the full page):

- connect(): loads the MJCF of `config.model_path`, puts every joint at its home posture with
  zero velocity. Simulated time advances only inside `write()` (one control period each) and
  `advance()`; it stands still between calls in lockstep, and follows the wall clock in
  realtime pacing.
- INACTIVE (before activate, after deactivate): motors unpowered, zero torque. A robot that is
  advanced while inactive sags under gravity, as an unbraked real arm would.
- ACTIVE, TORQUE mode: the command is the motor torque, clipped to `torque_limit`.
  POSITION mode: the joint controller's own servo runs at the physics rate inside MuJoCo,
  tau = clip(kp (target - q) - kd dq, +-torque_limit) with the joint's `pid` gains
  (`actuators.py`); targets are clipped to `position_limits`. Clipped commands are counted per
  joint in `stats.clamped`; servo torques that hit the limit in `stats.saturated`.
- FAULT (the stack's safe state): the servo holds the position latched at the fault,
  tau = clip(kp (q_fault - q) - kd dq, +-torque_limit). Commands are dropped, but each
  `write()` still advances one period, so the device keeps time and its safe behaviour plays out.
- read(): time [s], position [rad], velocity [rad/s] and measured torque [N m] in config order;
  torque is the actuator torque on the joint (`qfrc_actuator`) during the last physics step, as
  a joint torque sensor reports it, with the noise and quantization of `config.sensors`.

The fast path (`MujocoRobot(config, fast=True)`, the default) gathers and measures the
joints in one sensor call (`JointSensors.measure_at`) and clips and counts a command in one
compiled kernel; `fast=False` runs the numpy code beside it. Both give the same numbers and
draw the same noise (tests/test_sensors.py).

Simulation only (never to be used by the stack above the HAL, which must run unchanged on the
real robot): perturbations and their ground truth, `true_state()`, `model`/`data`, `render()`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numba
import numpy as np

from torobo.compiling import announced
from torobo.hal.config import HalConfig
from torobo.hal.errors import ConfigError, LifecycleError, SimulationRequestError
from torobo.hal.mujoco.actuators import JointActuators
from torobo.hal.mujoco.perturbation import (
    AppliedWrench,
    JointTorque,
    Perturbation,
    Perturbations,
    WrenchAt,
    WrenchHook,
    constant,
)
from torobo.hal.mujoco.render import FrameRenderer, Marker, open_viewer
from torobo.hal.mujoco.sensors import JointSensors
from torobo.hal.pacing import Pacer
from torobo.hal.robot import Command, CommandMode, JointState, LifecycleState, Robot, RobotStats

VIEWER_PERIOD = 1.0 / 60.0  # s of wall time between viewer refreshes
DEFAULT_CAMERA = "front_right"


@dataclass
class SimStats(RobotStats):
    """RobotStats plus what only the simulation knows.

    Args:
        late_periods: realtime pacing: control periods the simulation ran with the previous
            command held because `write()` came after the period had passed.
        saturated: per joint, config order: control periods in which the device-side servo
            (POSITION mode or the FAULT hold) hit the torque limit at some physics step.
    """

    late_periods: int = 0
    saturated: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


class MujocoRobot(Robot):
    """A robot YAML's robot simulated in MuJoCo.

    Args:
        config: the validated robot config (joint order = config order; the model's joints,
            actuators and DoFs are mapped by name, whatever their order in the MJCF).
        fast: the fast read and write path (same numbers, same noise).
    """

    stats: SimStats

    def __init__(self, config: HalConfig, *, fast: bool = True) -> None:
        super().__init__(config.joint_names)
        self.config = config
        self.fast = fast
        self.period = 1.0 / config.control.rate_hz
        self.stats = SimStats(
            clamped=np.zeros(self.n_joints, dtype=np.int64),
            saturated=np.zeros(self.n_joints, dtype=np.int64),
        )
        self._torque_limit = config.joint_array("torque_limit")
        self._torque_lo = -self._torque_limit
        self._servo_limit = self._torque_limit * (1 - 1e-9)  # at the limit, to rounding
        limits = np.array([j.position_limits for j in config.joints.values()], dtype=float)
        self._position_lo, self._position_hi = limits[:, 0], limits[:, 1]
        self._model: mujoco.MjModel | None = None
        self._data: mujoco.MjData | None = None
        self._reading: JointState | None = None
        self._viewer: Any = None  # MuJoCo's viewer handle while open
        self._viewer_synced = 0.0
        self._periods = 0  # control periods simulated since connect

    # -- lifecycle hooks -------------------------------------------------------------------
    def _do_connect(self) -> None:
        path = self.config.model_path
        try:
            model = mujoco.MjModel.from_xml_path(str(path))
        except ValueError as exc:
            raise ConfigError(f"{path}: the model does not load: {exc}") from None
        where = self.config.path or "robot config"
        joints, actuators = [], []
        for name in self.joint_names:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            act = [a for a in range(model.nu) if jid >= 0 and model.actuator_trnid[a, 0] == jid]
            if not act:
                raise ConfigError(
                    f"{where}: joints.{name}: no actuated joint of that name in {path}"
                )
            a = act[0]
            if model.actuator_dyntype[a] != mujoco.mjtDyn.mjDYN_NONE or not np.array_equal(
                model.actuator_gear[a], [1, 0, 0, 0, 0, 0]
            ):
                raise ConfigError(
                    f"{where}: joints.{name}: its actuator in {path.name} must be a direct joint "
                    "motor (gear 1, no activation dynamics) so that commands are joint torques"
                )
            joints.append(jid)
            actuators.append(a)
        ids = np.array(joints)
        self._qadr = model.jnt_qposadr[ids].astype(np.intp)
        self._dadr = model.jnt_dofadr[ids].astype(np.intp)
        self._act = np.array(actuators)
        self._substeps = round(self.period / model.opt.timestep)
        if abs(self._substeps * model.opt.timestep - self.period) > 1e-9 or self._substeps < 1:
            raise ConfigError(
                f"{where}: control.rate_hz: the period {self.period} s is not a whole number of "
                f"model timesteps ({model.opt.timestep} s)"
            )
        pid = [j.pid for j in self.config.joints.values()]
        self._actuators = JointActuators(
            model,
            self._act,
            self._torque_limit,
            kp=np.array([g.kp for g in pid]),
            kd=np.array([g.kd for g in pid]),
        )
        data = mujoco.MjData(model)
        data.qpos[self._qadr] = self.config.joint_array("home")
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        self._model, self._data = model, data
        # views of the data's arrays, fixed for its life (an attribute of MjData makes a new
        # view each time it is read)
        self._qpos, self._qvel, self._qfrc_actuator = data.qpos, data.qvel, data.qfrc_actuator
        self._ctrl = data.ctrl
        self._bad_acceleration = data.warning[mujoco.mjtWarning.mjWARN_BADQACC]  # live view
        options = self.config.backend.mujoco
        self._command = np.empty(self.n_joints)  # fast: the clipped command
        with announced("the MuJoCo backend's kernels"):
            self._sensors = JointSensors(
                self.config.sensors, options.seed, self.n_joints, fast=self.fast
            )
            if self.fast:  # compile (or load from the cache) now, not at the first write
                _clip(
                    self._command,
                    self._torque_lo,
                    self._torque_limit,
                    self._command,
                    self.stats.clamped.copy(),
                )
        self._perturbations = Perturbations(model, data)
        self._pacer = Pacer(options.pacing == "realtime", self.period)
        self._frames = FrameRenderer(model)
        self._reading = None
        if options.viewer:
            self._viewer = open_viewer(model, data)

    def _do_activate(self) -> None:
        self._motors_off()

    def _do_deactivate(self) -> None:
        if self.state is not LifecycleState.FAULT:  # in FAULT the safe hold stays on
            self._motors_off()

    def _do_close(self) -> None:
        self._frames.close()
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    def _do_safe_stop(self) -> None:
        hold = np.clip(self._sim.qpos[self._qadr], self._position_lo, self._position_hi)
        self._actuators.servo_mode()
        self._sim.ctrl[self._act] = hold

    def _do_clear_fault(self) -> None:
        self._motors_off()

    def _now(self) -> float:
        return float(self._data.time) if self._data is not None else 0.0

    def _motors_off(self) -> None:
        """Zero motor torque; the wall clock is re-anchored at the next paced step."""
        self._actuators.torque_mode()
        self._sim.ctrl[self._act] = 0.0
        self._pacer.reset()

    # -- I/O -------------------------------------------------------------------------------
    def _do_read(self) -> JointState:
        if self._reading is None:  # one sample per physics state: repeated reads agree
            if self.fast:
                rows = self._sensors.measure_at(
                    self._qpos, self._qvel, self._qfrc_actuator, self._qadr, self._dadr
                )
                rows.setflags(write=False)  # and so the rows, views of it
                self._reading = JointState(float(self._sim.time), rows[0], rows[1], rows[2])
            else:
                q, dq, tau = self._sensors.measure(*self._true_arrays())
                self._reading = _frozen_state(float(self._sim.time), q, dq, tau)
        return self._reading

    def write(self, command: Command) -> None:
        """Apply `command` and advance the simulation by one control period (see
        `Robot.write`). In FAULT the command is dropped and the period still passes under the
        safe hold."""
        periods = self._periods
        super().write(command)
        if self.state is LifecycleState.FAULT and self._periods == periods:
            self._advance_periods(1)

    def _do_write(self, command: Command) -> None:
        value = command.value
        if command.mode is CommandMode.TORQUE:
            lo, hi = self._torque_lo, self._torque_limit
        else:
            lo, hi = self._position_lo, self._position_hi
        if self.fast:
            value = _clip(value, lo, hi, self._command, self.stats.clamped)
        else:
            clipped = (value < lo) | (value > hi)
            if clipped.any():
                self.stats.clamped += clipped
                value = np.clip(value, lo, hi)
        realtime = self._pacer.realtime
        if realtime:
            self._catch_up()
            if self.state is LifecycleState.FAULT:  # the physics diverged while catching up
                return
        want_servo = command.mode is CommandMode.POSITION
        if self._actuators.servo != want_servo:
            (self._actuators.servo_mode if want_servo else self._actuators.torque_mode)()
        self._ctrl[self._act] = value
        self._run_period()
        if realtime:
            self._pacer.wait_until(self._sim.time)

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
        return float(self._sim.time)

    def true_state(self) -> JointState:
        """The noise-free joint state (ground truth; config order)."""
        self._require_connected("true_state")
        return _frozen_state(float(self._sim.time), *(a.copy() for a in self._true_arrays()))

    def advance(self, duration: float) -> None:
        """Let `duration` [s] of simulated time pass (whole control periods, rounded) with the
        current behaviour held: the last command when ACTIVE, zero torque when INACTIVE, the
        safe hold in FAULT. Paced like `write()`."""
        self._require_connected("advance")
        self._advance_periods(round(duration / self.period))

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
        dof = int(self._dadr[self.joint_names.index(joint)])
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
        if (site is None) == (body is None):
            raise SimulationRequestError(
                "give exactly one of site= or body= for the point of application"
            )
        kind, name = ("site", site) if site is not None else ("body", body)
        obj = mujoco.mjtObj.mjOBJ_SITE if kind == "site" else mujoco.mjtObj.mjOBJ_BODY
        model = self.model  # connected, as checked above
        oid = mujoco.mj_name2id(model, obj, name)
        if oid < 0:
            count = model.nsite if kind == "site" else model.nbody
            known = [mujoco.mj_id2name(model, obj, i) for i in range(count)]
            raise SimulationRequestError(
                f"no {kind} `{name}` in the model ({kind}s: {', '.join(map(str, known))})"
            )
        body_id = int(model.site_bodyid[oid]) if kind == "site" else oid
        return self._perturbations.add(
            WrenchAt(
                f"{kind}:{name}",
                body_id,
                oid if kind == "site" else None,
                hook,
                self._start(start),
                duration,
            )
        )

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
        if self._viewer is None:
            self._viewer = open_viewer(self._model, self._data, key_callback)
        return self._viewer

    @property
    def external_torque(self) -> np.ndarray:
        """Ground truth: the joint-space external torque [N m] that acted during the last
        physics step, config order, positive along each joint axis (joint torques plus J^T of
        every applied wrench, as MuJoCo mapped them). Contacts are not included."""
        self._require_connected("external_torque")
        return self._perturbations.qfrc.take(self._dadr)  # a new array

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

    # -- stepping --------------------------------------------------------------------------
    def _start(self, start: float | None) -> float:
        return float(self._sim.time) if start is None else float(start)

    def _catch_up(self) -> None:
        """Realtime: run the periods the caller missed with the current command held."""
        missed = self._pacer.missed_periods(self._sim.time)
        if missed:
            self.stats.late_periods += missed
            for _ in range(missed):
                self._run_period()

    def _advance_periods(self, n: int) -> None:
        for _ in range(n):
            self._catch_up()
            self._run_period()
            self._pacer.wait_until(self._sim.time)

    def _run_period(self) -> None:
        """One control period of physics: external forces are evaluated every step."""
        model, data, perturbations = self._model, self._sim, self._perturbations
        resets = self._bad_acceleration.number
        servo = self._actuators.servo
        saturated = np.zeros(self.n_joints, dtype=bool) if servo else None
        for _ in range(self._substeps):
            mujoco.mj_step1(model, data)
            perturbations.apply()
            mujoco.mj_step2(model, data)
            if servo:
                saturated |= np.abs(data.qfrc_actuator[self._dadr]) >= self._servo_limit
        if servo:
            self.stats.saturated += saturated
        self._periods += 1
        self._reading = None
        if self._bad_acceleration.number != resets:  # MuJoCo reset the data: it diverged
            self.raise_fault(
                "the simulation diverged (non-finite acceleration) and MuJoCo reset it; "
                "check the commanded torques, gains and applied forces"
            )
        if self._viewer is not None:
            self._sync_viewer()

    def _sync_viewer(self) -> None:
        now = time.perf_counter()
        if now - self._viewer_synced >= VIEWER_PERIOD:
            viewer = self._viewer
            assert viewer is not None  # synced while open
            if not viewer.is_running():
                self._viewer = None
                return
            viewer.sync()
            self._viewer_synced = now

    def _true_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = self._sim
        return d.qpos[self._qadr], d.qvel[self._dadr], d.qfrc_actuator[self._dadr]

    @property
    def _sim(self) -> mujoco.MjData:
        """The data, in the code that runs connected (`_data` is None before connect)."""
        assert self._data is not None
        return self._data

    def _require_connected(self, what: str) -> None:
        if self._data is None:
            raise LifecycleError(f"{what} needs a connected robot; call connect() first")


def _frozen_state(t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> JointState:
    """A JointState whose arrays cannot be changed by the caller (it may be read twice)."""
    for a in (q, dq, tau):
        a.flags.writeable = False
    return JointState(t, q, dq, tau)


@numba.njit(cache=True, nogil=True)
def _clip(value, lo, hi, out, clamped):
    """`value` clipped to [lo, hi] into `out`, each clipped joint counted in `clamped`; returns
    `out`. A value past neither bound is copied as it is, as np.clip leaves it."""
    for i in range(value.shape[0]):
        x = value[i]
        if x < lo[i]:
            clamped[i] += 1
            x = lo[i]
        elif x > hi[i]:
            clamped[i] += 1
            x = hi[i]
        out[i] = x
    return out
