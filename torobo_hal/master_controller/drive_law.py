"""The torque each virtual joint gets in one device period, by its drive state: the brake's
damped hold, the current reference through the torque constant, the PID on a position-like
reference (with the gravity feed-forward), the via-point trajectory, or the given
external-force-following law."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import numpy as np

from torobo.hal.config import HalConfig, MasterControllerBackend
from torobo.hal.master_controller.joint_drives import JointDrives
from torobo.hal.master_controller.messages import ControlMode
from torobo.hal.master_controller.trajectory import RUNNING
from torobo.hal.robot import JointState


class ForceFollowing(Protocol):
    """The law of the external-force-following mode over all joints (config order)."""

    def defaults(self) -> dict[int, np.ndarray]:
        """Its settings by parameter number (`UNVERIFIED.parameters`), per joint."""

    def reset(self, q: np.ndarray, settings: Mapping[int, np.ndarray]) -> None:
        """Start afresh at position `q` [rad] with the settings (and PID gains, parameter
        numbers 1-4) by number, per joint."""

    def step(
        self, q: np.ndarray, dq: np.ndarray, effort: np.ndarray, reference: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One device period: (torque [N m], target [rad], excess torque [N m]) from the
        measured state and effort and the host's position references [rad]."""


class DriveLaw:
    """Computes the joint torques [N m] (config order) from the drives and the measurement.

    Args:
        config: the robot config (`pid` gains of the hold, torque limits, limits, the torque
            constant of `backend.master_controller`).
        period: the device period [s].
        follower: the external-force-following law, or None (the
            mode holds instead).
    """

    def __init__(self, config: HalConfig, period: float, follower: ForceFollowing | None) -> None:
        mc = config.backend.section_as(MasterControllerBackend)
        self._kt = config.per_joint(mc.torque_constant, config.joint_names)
        self._torque_limit = config.joint_array("torque_limit")
        limits = np.array([j.position_limits for j in config.joints.values()], dtype=float)
        self._lo, self._hi = limits[:, 0], limits[:, 1]
        self._hold_kp = np.array([j.pid.kp for j in config.joints.values()])
        self._hold_kd = np.array([j.pid.kd for j in config.joints.values()])
        self._period = period
        self._follower = follower

    def torque(self, d: JointDrives, reading: JointState, now: float) -> np.ndarray:
        """The torques of one period at device time `now` [s] from `reading` (the
        simulation's JointState), clipped to the limits; the drives keep the torque, the
        target, the excess torque and the velocity."""
        q, dq = reading.position, reading.velocity
        n = len(q)
        hold = self._hold_kp * (d.hold_at - q) - self._hold_kd * dq
        tau = np.zeros(n)
        target = d.hold_at.copy()
        following = [
            j
            for j in range(n)
            if d.servo[j] and not d.errors[j] and d.mode[j] is ControlMode.EXTERNAL_FORCE_FOLLOWING
        ]
        if following and self._follower is not None:
            if d.follow_fresh:
                self._follower.reset(q, d.params.settings())
                d.follow_fresh = False
            torque, follow_target, d.excess = self._follower.step(
                q, dq, reading.torque - d.offset, d.ref[1]
            )
        for j in range(n):
            mode = d.mode[j]
            if not d.servo[j]:
                tau[j] = hold[j] if d.brake[j] else 0.0
            elif d.errors[j] or mode is ControlMode.ROTATION_FIXED:
                tau[j] = hold[j]
            elif mode is ControlMode.CURRENT:
                tau[j] = self._kt[j] * d.ref[0, j]
                target[j] = q[j]
            elif mode is ControlMode.EXTERNAL_FORCE_FOLLOWING:
                if self._follower is None:
                    tau[j] = hold[j]
                else:
                    tau[j], target[j] = torque[j], follow_target[j]
            else:
                tau[j], target[j] = self._pid(d, j, mode, q[j], dq[j], now)
        d.follow_fresh = d.follow_fresh or not following
        d.torque = np.clip(tau, -self._torque_limit, self._torque_limit)
        d.target = target
        d.last_velocity = dq.copy()
        return d.torque

    def current(self, torque: np.ndarray) -> np.ndarray:
        """The motor currents [A] of joint torques [N m]."""
        return torque / self._kt

    def _pid(self, d: JointDrives, j: int, mode: ControlMode, q: float, dq: float, now: float):
        """The joint's PID on its reference (position-like modes): (torque, target)."""
        p = d.params
        if mode is ControlMode.VELOCITY:
            d.ref[1, j] = min(
                max(d.ref[1, j] + d.ref[2, j] * self._period, self._lo[j]), self._hi[j]
            )
        elif mode in (ControlMode.TRAJECTORY, ControlMode.ONLINE_TRAJECTORY):
            traj = d.trajectory[j]
            if mode is ControlMode.ONLINE_TRAJECTORY and traj.queue and traj.status != RUNNING:
                d.start_trajectory(j, now, q)
            point = traj.at(now)
            if point is not None:
                d.ref[1, j], d.ref[2, j], d.ref[3, j] = point
        error = d.ref[1, j] - q
        windup = p[j, "windup_limit"]
        d.integral[j] = min(max(d.integral[j] + p[j, "ki"] * error * self._period, -windup), windup)
        tau = (
            p[j, "kp"] * error + p[j, "kd"] * (d.ref[2, j] - dq) + d.integral[j] + d.dynamics[0, j]
        )
        return tau, d.ref[1, j]
