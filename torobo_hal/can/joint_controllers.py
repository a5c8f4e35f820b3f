"""The virtual Torobo's joint controllers: each node's state machine (DISABLED, ENABLED,
HOLD), the command it applies, its watchdog, and the torque its servo law asks for."""

from __future__ import annotations

import numpy as np

from torobo.hal.can.messages import CommandSet, ErrorCode, NodeState, Request
from torobo.hal.config import HalConfig
from torobo.hal.robot import CommandMode


class JointControllers:
    """Every node's state and command, per joint (config order). No bus, no simulation:
    given the measured state, it says what torque each joint gets.

    Args:
        config: the robot config (joint limits, `pid` gains, `home`).
    """

    def __init__(self, config: HalConfig) -> None:
        self._torque_limit = config.joint_array("torque_limit")
        limits = np.array([j.position_limits for j in config.joints.values()], dtype=float)
        self._position_lo, self._position_hi = limits[:, 0], limits[:, 1]
        self._kp = np.array([j.pid.kp for j in config.joints.values()])
        self._kd = np.array([j.pid.kd for j in config.joints.values()])
        self.reset(config.joint_array("home"))

    def reset(self, hold_at: np.ndarray) -> None:
        """Power-up: every node DISABLED, its brakes holding at `hold_at` [rad]."""
        n = len(hold_at)
        self.state = [NodeState.DISABLED] * n
        self.error = [ErrorCode.NONE] * n
        self._mode: list[CommandMode | None] = [None] * n
        self._value = np.zeros(n)
        self._fresh_at = np.zeros(n)  # device time of the last command taken [s]
        self._hold_at = hold_at.copy()

    def latch(self, j: int, error: ErrorCode, q: float) -> None:
        """Enter HOLD at the current posture `q` [rad] (a hold already latched keeps its
        reason)."""
        if self.state[j] is NodeState.HOLD:
            return
        self.state[j], self.error[j], self._mode[j] = NodeState.HOLD, error, None
        self._hold_at[j] = q

    def control(self, request: Request, joints, q: np.ndarray) -> None:
        """A host's NODE_CONTROL for `joints` (None entries: no such node), at posture `q`."""
        for j in joints:
            if j is None:
                continue
            state = self.state[j]
            if request is Request.HOLD:
                self.latch(j, ErrorCode.HOST_HOLD, q[j])
            elif request is Request.ENABLE and state is NodeState.DISABLED:
                self.state[j], self._mode[j], self._hold_at[j] = NodeState.ENABLED, None, q[j]
            elif request is Request.DISABLE and state is NodeState.ENABLED:
                self.state[j], self._mode[j], self._hold_at[j] = NodeState.DISABLED, None, q[j]
            elif request is Request.CLEAR_FAULT and state is NodeState.HOLD:
                self.state[j], self.error[j], self._hold_at[j] = (
                    NodeState.DISABLED,
                    ErrorCode.NONE,
                    q[j],
                )

    def apply(self, slots: np.ndarray, f: CommandSet, now: float, q: np.ndarray) -> None:
        """Take one bus's command set at device time `now` [s]: each enabled node gets its
        slot. A slot count other than the bus's joints, or a value outside the joint's
        limits, latches HOLD."""
        if len(f.values) != len(slots):
            for j in slots:
                self.latch(j, ErrorCode.ARRANGEMENT, q[j])
            return
        if f.mode is CommandMode.TORQUE:
            lo, hi = -self._torque_limit, self._torque_limit
        else:
            lo, hi = self._position_lo, self._position_hi
        for j, v in zip(slots, f.values, strict=True):
            if self.state[j] is not NodeState.ENABLED:
                continue
            if not lo[j] <= v <= hi[j]:
                self.latch(j, ErrorCode.COMMAND_RANGE, q[j])
                continue
            self._mode[j], self._value[j], self._fresh_at[j] = f.mode, v, now

    def torque(
        self, now: float, q: np.ndarray, dq: np.ndarray, watchdog_timeout: float
    ) -> np.ndarray:
        """The joint torques [N m] for one control period at device time `now` [s] and state
        (q [rad], dq [rad/s]): the command of each enabled node, or the servo law
        tau = clip(kp (target - q) - kd dq, +-torque_limit) to its position target or its
        hold. A node whose last command is older than `watchdog_timeout` [s] latches HOLD."""
        n = len(q)
        for j in range(n):
            if (
                self.state[j] is NodeState.ENABLED
                and self._mode[j] is not None
                and now - self._fresh_at[j] > watchdog_timeout + 1e-9
            ):
                self.latch(j, ErrorCode.WATCHDOG, q[j])
        target = self._hold_at.copy()
        torque_mode = np.zeros(n, dtype=bool)
        for j in range(n):
            if self.state[j] is NodeState.ENABLED and self._mode[j] is not None:
                if self._mode[j] is CommandMode.TORQUE:
                    torque_mode[j] = True
                else:
                    target[j] = self._value[j]
        servo = self._kp * (target - q) - self._kd * dq
        return np.clip(
            np.where(torque_mode, self._value, servo), -self._torque_limit, self._torque_limit
        )
