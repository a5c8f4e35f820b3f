"""What the CAN backend counts: the HAL's stats plus what the bus saw."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from torobo.hal.robot import RobotStats


@dataclass
class CanStats(RobotStats):
    """RobotStats plus what the bus saw. Per joint in config order unless said.

    Args:
        requests: request rounds sent (a command or SYNC frame on every bus).
        lost: statuses that did not come within the timeout; the joint's last value was held.
        stale: statuses that came with an old counter (late, or repeated), ignored.
        duplicates: extra copies of a status already received, ignored.
        restarts: boot-up heartbeats of a node after connect.
        bus_errors: per bus: error frames received and frames the bus refused.
        foreign: per bus: frames from nodes that are not configured on that bus, and frames
            with a host's id that this host did not send (a second sender: a fault).
    """

    requests: int = 0
    lost: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    stale: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    duplicates: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    restarts: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    bus_errors: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    foreign: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @classmethod
    def zeros(cls, n_joints: int, n_buses: int) -> CanStats:
        """All counters at zero for `n_joints` joints on `n_buses` buses."""
        return cls(
            clamped=np.zeros(n_joints, dtype=np.int64),
            lost=np.zeros(n_joints, dtype=np.int64),
            stale=np.zeros(n_joints, dtype=np.int64),
            duplicates=np.zeros(n_joints, dtype=np.int64),
            restarts=np.zeros(n_joints, dtype=np.int64),
            bus_errors=np.zeros(n_buses, dtype=np.int64),
            foreign=np.zeros(n_buses, dtype=np.int64),
        )
