"""The joint state the controllers' plausible statuses carry, and each controller's clock."""

from __future__ import annotations

import numpy as np

from torobo.hal.master_controller.controller_map import ControllerMap
from torobo.hal.master_controller.messages import StatusPacket
from torobo.hal.master_controller.protocol import UNVERIFIED
from torobo.hal.plausibility import PlausibilityCheck


class Readings:
    """The latest plausible values per joint (config order) and per controller.

    Args:
        controllers: the controllers and their joints.
        home: the joint positions [rad] until the first status.
        plausibility: the shared check, told of every status taken.
    """

    def __init__(
        self, controllers: ControllerMap, home: np.ndarray, plausibility: PlausibilityCheck
    ) -> None:
        self._map = controllers
        self._plausibility = plausibility
        m, n = len(controllers), len(home)
        self.q, self.dq, self.tau = home.copy(), np.zeros(n), np.zeros(n)
        self.clock = np.full(m, -1, dtype=np.int64)  # each controller's last clock [counts]
        self.last_status: list[StatusPacket | None] = [None] * m

    def take(self, c: int, s: StatusPacket, requests: int) -> None:
        """A plausible status of controller `c` becomes its joints' state."""
        t = s.timestamp * UNVERIFIED.timestamp_s
        slots = self._map.slots[c]
        for k, js in enumerate(s.joints):
            self._plausibility.take(int(slots[k]), js.position, t, requests)
        self.q[slots] = [j.position for j in s.joints]
        self.dq[slots] = [j.velocity for j in s.joints]
        self.tau[slots] = [j.effort for j in s.joints]
        self.clock[c] = s.timestamp
        self.last_status[c] = s

    def now(self) -> float:
        """Device time [s]: the latest controller clock (0 before any status)."""
        return max(0, int(self.clock.max())) * UNVERIFIED.timestamp_s
