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
draw the same noise (tests/hal/test_sensors.py).

Simulation only (never to be used by the stack above the HAL, which must run unchanged on the
real robot): perturbations and their ground truth, `true_state()`, `model`/`data`, `render()`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from torobo.compiling import announced
from torobo.hal.config import HalConfig
from torobo.hal.mujoco.actuators import JointActuators
from torobo.hal.mujoco.command_bounds import CommandBounds
from torobo.hal.mujoco.data_views import DataViews
from torobo.hal.mujoco.joint_map import at_home, load_model
from torobo.hal.mujoco.physics_period import PhysicsPeriod
from torobo.hal.mujoco.sensors import JointSensors
from torobo.hal.mujoco.simulation_api import SimulationApi, frozen_state
from torobo.hal.pacing import Pacer
from torobo.hal.robot import Command, CommandMode, JointState, LifecycleState, Robot, RobotStats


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


class MujocoRobot(SimulationApi, Robot):
    """A robot YAML's robot simulated in MuJoCo (the robot interface; the simulation-only
    surface is `SimulationApi`'s).

    Args:
        config: the validated robot config (joint order = config order; the model's joints,
            actuators and DoFs are mapped by name, whatever their order in the MJCF).
        fast: the fast read and write path (same numbers, same noise).
    """

    def __init__(self, config: HalConfig, *, fast: bool = True) -> None:
        super().__init__(config.joint_names)
        self.config = config
        self.fast = fast
        self.period = 1.0 / config.control.rate_hz
        self.stats = SimStats(
            clamped=np.zeros(self.n_joints, dtype=np.int64),
            saturated=np.zeros(self.n_joints, dtype=np.int64),
        )
        self._bounds = CommandBounds(config, fast=fast)
        self._detached()
        self._reading: JointState | None = None
        self._periods = 0  # control periods simulated since connect

    # -- lifecycle hooks -------------------------------------------------------------------
    def _do_connect(self) -> None:
        model, joints = load_model(self.config, self.period)
        self._actuators = JointActuators.for_config(model, joints.act, self.config)
        data = at_home(model, joints, self.config.joint_array("home"))
        self._views = views = DataViews.of(data)
        options = self.config.backend.mujoco
        with announced("the MuJoCo backend's kernels"):
            self._sensors = JointSensors(
                self.config.sensors, options.seed, self.n_joints, fast=self.fast
            )
            self._bounds.warm_up()  # now, not at the first write
        self._attach(model, data, joints)
        self._physics = PhysicsPeriod(
            model, data, joints, views, self._perturbations, self._bounds.servo_limit
        )
        self._pacer = Pacer(options.pacing == "realtime", self.period)
        self._reading = None
        if options.viewer:
            self._viewer.open(model, data)

    def _do_activate(self) -> None:
        self._motors_off()

    def _do_deactivate(self) -> None:
        if self.state is not LifecycleState.FAULT:  # in FAULT the safe hold stays on
            self._motors_off()

    def _do_close(self) -> None:
        self._close_views()

    def _do_safe_stop(self) -> None:
        hold = self._bounds.hold(self._data.qpos[self._joints.qadr])
        self._actuators.servo_mode()
        self._data.ctrl[self._joints.act] = hold

    def _do_clear_fault(self) -> None:
        self._motors_off()

    def _now(self) -> float:
        return float(self._data.time) if self._data is not None else 0.0

    def _motors_off(self) -> None:
        """Zero motor torque; the wall clock is re-anchored at the next paced step."""
        self._actuators.torque_mode()
        self._data.ctrl[self._joints.act] = 0.0
        self._pacer.reset()

    # -- I/O -------------------------------------------------------------------------------
    def _do_read(self) -> JointState:
        if self._reading is None:  # one sample per physics state: repeated reads agree
            if self.fast:
                v, joints = self._views, self._joints
                rows = self._sensors.measure_at(
                    v.qpos, v.qvel, v.qfrc_actuator, joints.qadr, joints.dadr
                )
                rows.setflags(write=False)  # and so the rows, views of it
                self._reading = JointState(float(self._data.time), rows[0], rows[1], rows[2])
            else:
                q, dq, tau = self._sensors.measure(*self._true_arrays())
                self._reading = frozen_state(float(self._data.time), q, dq, tau)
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
        value = self._bounds.clip(command.mode, command.value, self.stats.clamped)
        realtime = self._pacer.realtime
        if realtime:
            self._catch_up()
            if self.state is LifecycleState.FAULT:  # the physics diverged while catching up
                return
        want_servo = command.mode is CommandMode.POSITION
        if self._actuators.servo != want_servo:
            (self._actuators.servo_mode if want_servo else self._actuators.torque_mode)()
        self._views.ctrl[self._joints.act] = value
        self._run_period()
        if realtime:
            self._pacer.wait_until(self._data.time)

    def advance(self, duration: float) -> None:
        """Let `duration` [s] of simulated time pass (whole control periods, rounded) with the
        current behaviour held: the last command when ACTIVE, zero torque when INACTIVE, the
        safe hold in FAULT. Paced like `write()`."""
        self._require_connected("advance")
        self._advance_periods(round(duration / self.period))

    # -- stepping --------------------------------------------------------------------------
    def _catch_up(self) -> None:
        """Realtime: run the periods the caller missed with the current command held."""
        missed = self._pacer.missed_periods(self._data.time)
        if missed:
            self.stats.late_periods += missed
            for _ in range(missed):
                self._run_period()

    def _advance_periods(self, n: int) -> None:
        for _ in range(n):
            self._catch_up()
            self._run_period()
            self._pacer.wait_until(self._data.time)

    def _run_period(self) -> None:
        """One control period of physics, then its accounting and the divergence check."""
        saturated, diverged = self._physics.run(self._actuators.servo)
        if saturated is not None:
            self.stats.saturated += saturated
        self._periods += 1
        self._reading = None
        if diverged:  # MuJoCo reset the data
            self.raise_fault(
                "the simulation diverged (non-finite acceleration) and MuJoCo reset it; "
                "check the commanded torques, gains and applied forces"
            )
        self._viewer.sync()
