"""A test double of the robot interface (the HAL's mock hardware, as ros2_control's
mock_components): a robot without physics, for loop tests that need no dynamics and for
measuring the stack's own cost. `read()` returns the state in its attributes, `write()` keeps
the command and advances the device clock by one period."""

from __future__ import annotations

import numpy as np

from torobo.hal.config import HalConfig
from torobo.hal.robot import Command, JointState, Robot


class NullRobot(Robot):
    """Reads `position` [rad], `velocity` [rad/s] and `torque` [N m] (config order, changeable
    by the caller between ticks); time advances by one control period per `write()`, also in
    FAULT, as a device keeps time.

    Args:
        config: the robot config (joints, home posture, rate).
        torque: the measured torque to report [N m] (default zero), e.g. the gravity torque
            at home so that the estimated excess torque is zero.
    """

    def __init__(self, config: HalConfig, torque: np.ndarray | None = None) -> None:
        super().__init__(config.joint_names)
        self.period = 1.0 / config.control.rate_hz
        self.position = config.joint_array("home")
        self.velocity = np.zeros(self.n_joints)
        self.torque = np.zeros(self.n_joints) if torque is None else np.array(torque, float)
        self.time = 0.0
        self.last_command: Command | None = None

    def write(self, command: Command) -> None:
        super().write(command)
        self.time += self.period

    def _do_connect(self) -> None:
        pass

    def _do_activate(self) -> None:
        pass

    def _do_read(self) -> JointState:
        return JointState(self.time, self.position, self.velocity, self.torque)

    def _do_write(self, command: Command) -> None:
        self.last_command = command

    def _do_deactivate(self) -> None:
        pass

    def _do_close(self) -> None:
        pass

    def _do_safe_stop(self) -> None:
        pass

    def _do_clear_fault(self) -> None:
        pass

    def _now(self) -> float:
        return self.time
