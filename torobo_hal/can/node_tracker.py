"""What the host knows of each node from the node itself: whether it has been heard since
connect, and the state and error it last reported."""

from __future__ import annotations

import numpy as np

from torobo.hal.can.messages import ErrorCode, NodeState


class NodeTracker:
    """Per joint (config order), the node's last word about itself.

    Args:
        n: the number of joints (one node each).
    """

    def __init__(self, n: int) -> None:
        self.heard = np.zeros(n, dtype=bool)  # a heartbeat came since connect began
        self.state = [NodeState.BOOT] * n  # as last reported
        self.error = [ErrorCode.NONE] * n

    def heartbeat(self, j: int, state: NodeState) -> bool:
        """Take a heartbeat of joint `j`'s node; True if it is a boot-up after an earlier
        heartbeat (the node restarted)."""
        restarted = state is NodeState.BOOT and bool(self.heard[j])
        self.heard[j] = True
        return restarted

    def report(self, j: int, state: NodeState, error: ErrorCode) -> None:
        """Take the state and error of a status of joint `j`'s node."""
        self.state[j], self.error[j] = state, error

    def holding(self) -> list[int]:
        """The joints whose node last reported HOLD."""
        return [j for j, s in enumerate(self.state) if s is NodeState.HOLD]

    def unheard(self) -> np.ndarray:
        """The joints whose node has sent no heartbeat yet."""
        return np.flatnonzero(~self.heard)
