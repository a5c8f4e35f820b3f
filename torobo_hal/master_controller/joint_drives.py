"""A virtual controller's joints as its drives keep them: servo and brake, the control mode,
latched error bits, the references the host sent, the via-point trajectories; and the joint
orders of the protocol that change them. The torque they give is `drive_law.py`'s."""

from __future__ import annotations

import numpy as np

from torobo.hal.config import HalConfig
from torobo.hal.master_controller.joint_parameters import ORDERS as PARAMETER_ORDERS
from torobo.hal.master_controller.joint_parameters import JointParameters
from torobo.hal.master_controller.messages import ControlMode, JointOrder
from torobo.hal.master_controller.protocol import UNVERIFIED
from torobo.hal.master_controller.trajectory import Trajectory, Via

STREAMING = (
    ControlMode.CURRENT,
    ControlMode.POSITION,
    ControlMode.VELOCITY,
    ControlMode.EXTERNAL_FORCE_FOLLOWING,
)
MODE_CODE = {ControlMode(k): v for k, v in UNVERIFIED.control_modes.items()}
_MODE_OF_CODE = {v: k for k, v in MODE_CODE.items()}
BIT = {name: bit for bit, (name, _) in UNVERIFIED.error_bits.items()}
_VIA = {
    JointOrder.VIA_ABS_LINEAR: ("linear", True),
    JointOrder.VIA_ABS_TRAPEZOIDAL: ("trapezoidal", True),
    JointOrder.VIA_ABS_DOUBLE_S: ("double_s", True),
    JointOrder.VIA_ABS_PVT: ("pvt", True),
    JointOrder.VIA_ABS_PVAT: ("pvat", True),
    JointOrder.VIA_REL_LINEAR: ("linear", False),
    JointOrder.VIA_REL_TRAPEZOIDAL: ("trapezoidal", False),
    JointOrder.VIA_REL_DOUBLE_S: ("double_s", False),
    JointOrder.VIA_REL_PVT: ("pvt", False),
    JointOrder.VIA_REL_PVAT: ("pvat", False),
}
_REFERENCES = (
    JointOrder.CURRENT,
    JointOrder.POSITION,
    JointOrder.VELOCITY,
    JointOrder.POSITION_VELOCITY,
    JointOrder.POSITION_VELOCITY_ACCELERATION,
)


class JointDrives:
    """Every joint's drive state (config order), as arrays and lists the drive law reads.

    Args:
        config: the robot config (joint limits, home posture).
        params: the joints' parameter table.
        q: the joint positions at power-up [rad]; dq: their velocities [rad/s].
    """

    def __init__(
        self, config: HalConfig, params: JointParameters, q: np.ndarray, dq: np.ndarray
    ) -> None:
        limits = np.array([j.position_limits for j in config.joints.values()], dtype=float)
        self._lo, self._hi = limits[:, 0], limits[:, 1]
        self._home = config.joint_array("home")
        self.params = params
        n = len(q)
        self.servo = np.zeros(n, dtype=bool)
        self.brake = np.ones(n, dtype=bool)
        self.errors = np.zeros(n, dtype=np.int64)
        self.mode = [ControlMode.POSITION] * n
        self.hold_at = q.copy()
        self.ref = np.zeros((5, n))  # rows: current [A], position, velocity, acceleration, effort
        self.dynamics = np.zeros((4, n))  # gravity, reference dynamics, current dynamics, inertia
        self.integral = np.zeros(n)
        self.fresh_at = np.zeros(n)  # device time of the last reference [s]
        self.offset = np.zeros(n)  # the effort offset taken [N m]
        self.trajectory = [Trajectory() for _ in range(n)]
        self.target = q.copy()  # the law's last target [rad]
        self.torque = np.zeros(n)  # the law's last torque [N m]
        self.excess = np.zeros(n)  # the force-following law's last excess torque [N m]
        self.follow_fresh = True  # the force-following law starts afresh at its next period
        self.last_velocity = dq.copy()  # of the last period, for the acceleration [rad/s]

    def boot(self, j: int, q: float) -> None:
        """Power-up of joint `j` at position `q` [rad]: servo off, brake on, no error."""
        self.servo[j], self.brake[j], self.errors[j] = False, True, 0
        self.mode[j], self.hold_at[j] = ControlMode.POSITION, q
        self.ref[:, j], self.dynamics[:, j], self.offset[j] = 0.0, 0.0, 0.0
        self.params.reset(j)
        self.trajectory[j] = Trajectory()

    def latch(self, j: int, bit: int, q: float) -> None:
        """Latch error `bit` on joint `j`; the first error holds it where it is (`q`)."""
        if not self.errors[j]:
            self.hold_at[j] = q
        self.errors[j] |= 1 << bit

    def watchdog(self, now: float, timeout: float, q: np.ndarray) -> None:
        """Latch the watchdog on every servo-on joint in a streaming mode whose last
        reference is older than `timeout` [s] at device time `now` [s]."""
        for j in range(len(q)):
            if (
                self.servo[j]
                and not self.errors[j]
                and self.mode[j] in STREAMING
                and now - self.fresh_at[j] > timeout + 1e-9
            ):
                self.latch(j, BIT["watchdog"], q[j])

    def apply(
        self, j: int, order: JointOrder, v: tuple, now: float, q: np.ndarray, effort: np.ndarray
    ) -> None:
        """Take one joint order for joint `j` at device time `now` [s], with the measured
        positions `q` [rad] and efforts [N m]."""
        if order in _REFERENCES:
            self._reference(j, order, v, now, q[j])
        elif order is JointOrder.DYNAMICS:
            self.dynamics[:, j] = v
        elif order is JointOrder.SERVO_ON:
            if not self.errors[j] and not self.servo[j]:
                self.servo[j], self.brake[j] = True, False
                self.enter(j, self.mode[j], now, q[j])
        elif order is JointOrder.SERVO_OFF:
            self.servo[j], self.brake[j], self.hold_at[j] = False, True, q[j]
        elif order in (JointOrder.BRAKE_ON, JointOrder.BRAKE_OFF) and not self.servo[j]:
            self.brake[j], self.hold_at[j] = order is JointOrder.BRAKE_ON, q[j]
        elif order is JointOrder.RESET:
            self.errors[j], self.hold_at[j] = 0, q[j]
            self.enter(j, self.mode[j], now, q[j])
        elif order is JointOrder.CONTROL_MODE:
            mode = _MODE_OF_CODE.get(round(v[0]))
            if mode is None:
                self.latch(j, BIT["unknown_order"], q[j])
            else:
                self.enter(j, mode, now, q[j])
        elif order is JointOrder.GET_EFFORT_OFFSET:
            self.offset[j] = effort[j]
        elif order in PARAMETER_ORDERS:
            self.params.apply(j, order, v)
        elif order in _VIA:
            kind, absolute = _VIA[order]
            position, velocity, acceleration, t = _via_values(kind, v)
            self.trajectory[j].append(Via(kind, position, velocity, acceleration, t, absolute))
        elif order is JointOrder.VIA_DOUBLE_S_POSITION:
            self.trajectory[j].append(Via("double_s", v[0]))
        elif order is JointOrder.VIA_CLEAR:
            self.trajectory[j].clear()
        elif order is JointOrder.TRAJECTORY_START:
            self.start_trajectory(j, now, q[j])
        elif order is JointOrder.TRAJECTORY_CANCEL:
            self.trajectory[j].cancel()
            self.ref[1, j], self.ref[2, j] = q[j], 0.0
        elif order is JointOrder.MOVE_HOME:
            self.trajectory[j].clear()
            self.trajectory[j].append(Via("double_s", float(self._home[j])))
            self.enter(j, ControlMode.TRAJECTORY, now, q[j])
            self.start_trajectory(j, now, q[j])

    def enter(self, j: int, mode: ControlMode, now: float, q: float) -> None:
        """Switch joint `j` to `mode`, bumpless: references start where the joint is (`q`)."""
        self.mode[j] = mode
        self.ref[:, j] = 0.0
        self.ref[1, j], self.integral[j], self.fresh_at[j] = q, 0.0, now
        if mode is ControlMode.EXTERNAL_FORCE_FOLLOWING:
            self.follow_fresh = True

    def start_trajectory(self, j: int, now: float, q: float) -> None:
        """Start joint `j`'s trajectory from `q` [rad] within its speed and acceleration."""
        p = self.params
        speed = p[j, "max_velocity"] * p[j, "velocity_override"]
        self.trajectory[j].start(now, q, speed, p[j, "max_acceleration"])

    def _reference(self, j: int, order: JointOrder, v: tuple, now: float, q: float) -> None:
        self.fresh_at[j] = now
        if order is JointOrder.CURRENT:
            self.ref[0, j] = v[0]
            return
        if order is JointOrder.VELOCITY:
            self.ref[2, j] = v[0]
            return
        if not self._lo[j] <= v[0] <= self._hi[j]:
            self.latch(j, BIT["reference_range"], q)
            return
        self.ref[1, j] = v[0]
        self.ref[2, j] = v[1] if order is not JointOrder.POSITION else 0.0
        self.ref[3, j] = v[2] if order is JointOrder.POSITION_VELOCITY_ACCELERATION else 0.0


def _via_values(kind: str, v: tuple[float, ...]) -> tuple[float, float, float, float]:
    """(position, velocity, acceleration, time) of a via-point order's values."""
    if kind == "pvt":
        return v[0], v[1], 0.0, v[2]
    if kind == "pvat":
        return v[0], v[1], v[2], v[3]
    return v[0], 0.0, 0.0, v[1]
