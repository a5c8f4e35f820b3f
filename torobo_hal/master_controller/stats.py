"""What the master-controller backend counts: the HAL's stats plus what the links saw."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from torobo.hal.robot import RobotStats


@dataclass
class MasterControllerStats(RobotStats):
    """RobotStats plus what the links saw, per controller (config order of
    `backend.master_controller.controllers`).

    Args:
        requests: command packets sent to every controller (ticks and lifecycle commands).
        lost: statuses that did not come in time; the controller's last values were held.
        stale: statuses echoing an older command (late), ignored.
        bad: packets that failed the length, header or CRC check.
        ahead: statuses echoing a host timestamp this host has not sent (a fault).
        resends: commands sent again for want of confirmation.
    """

    requests: int = 0
    lost: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    stale: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    bad: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    ahead: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    resends: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @classmethod
    def zeros(cls, n_joints: int, n_controllers: int) -> MasterControllerStats:
        """All counters at zero for `n_joints` joints on `n_controllers` controllers."""
        m = n_controllers
        return cls(
            clamped=np.zeros(n_joints, dtype=np.int64),
            lost=np.zeros(m, dtype=np.int64),
            stale=np.zeros(m, dtype=np.int64),
            bad=np.zeros(m, dtype=np.int64),
            ahead=np.zeros(m, dtype=np.int64),
            resends=np.zeros(m, dtype=np.int64),
        )
