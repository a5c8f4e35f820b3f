"""What the virtual Torobo's nodes say on the bus: the STATUS answering a request (values
saturated to what the frame carries, time wrapped like the real controllers' clock) and the
periodic HEARTBEAT with its own counter per node."""

from __future__ import annotations

import numpy as np

from torobo.hal.can.codec import Codec
from torobo.hal.can.messages import ErrorCode, Heartbeat, NodeState, Status
from torobo.hal.robot import JointState


class NodeFrames:
    """Makes the frames of the nodes (one per joint, config order).

    Args:
        codec: the protocol codec (signal ranges, the time field's wrap, counter modulus).
        node: per joint, its node id.
        heartbeat_hz: how often each node sends a heartbeat [1/s].
    """

    def __init__(self, codec: Codec, node: np.ndarray, heartbeat_hz: float) -> None:
        self._codec = codec
        self._node = node
        self._heartbeat_period = 1.0 / heartbeat_hz
        self._time_wrap = codec.signal_range("STATUS", "time")[1] + codec.resolution(
            "STATUS", "time"
        )
        self._ranges = [codec.signal_range("STATUS", s) for s in ("position", "velocity", "torque")]
        self.reset()
        self.next_heartbeat = 0.0  # wall time the next heartbeats are due [s]

    def reset(self) -> None:
        """Power-up: every node's heartbeat counter from 0."""
        self._heartbeat_counter = np.zeros(len(self._node), dtype=np.int64)

    def status(
        self, j: int, counter: int, state: NodeState, error: ErrorCode, reading: JointState
    ) -> Status:
        """Joint `j`'s status answering request `counter` from a reading of the simulation.
        A value the frame cannot carry is saturated: the host sees an implausible value."""
        (plo, phi), (vlo, vhi), (tlo, thi) = self._ranges
        return Status(
            node=int(self._node[j]),
            counter=counter,
            state=state,
            error=error,
            position=min(max(float(reading.position[j]), plo), phi),
            velocity=min(max(float(reading.velocity[j]), vlo), vhi),
            torque=min(max(float(reading.torque[j]), tlo), thi),
            time=reading.time % self._time_wrap,
        )

    def heartbeat(self, j: int, state: NodeState, error: ErrorCode) -> Heartbeat:
        """Joint `j`'s next heartbeat (its counter advances)."""
        c = int(self._heartbeat_counter[j])
        self._heartbeat_counter[j] = (c + 1) % self._codec.counter_modulus
        return Heartbeat(int(self._node[j]), c, state, error)

    def start_heartbeats(self, now: float) -> None:
        """The periodic heartbeats begin one period after wall time `now` [s] (the boot-up
        heartbeats were sent at `now`)."""
        self.next_heartbeat = now + self._heartbeat_period

    def heartbeat_due(self, now: float) -> bool:
        """Whether the heartbeats are due at wall time `now` [s]; if so, the next are
        scheduled one period later (not before `now`)."""
        if now < self.next_heartbeat:
            return False
        self.next_heartbeat = max(self.next_heartbeat + self._heartbeat_period, now)
        return True
