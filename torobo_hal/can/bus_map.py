"""Where each joint is on the buses: its bus, its node id, its slot in a command set.

The host and the virtual device read one arrangement from the same `backend.can` section, so
the two agree on it by construction."""

from __future__ import annotations

import numpy as np

from torobo.hal.can.codec import Codec
from torobo.hal.can.transport import bus_specs
from torobo.hal.config import CanBackend, HalConfig


class BusMap:
    """The buses of a robot YAML and the joints on each, in config order.

    Args:
        config: the validated robot config with a `backend.can` section.
        codec: the protocol codec, for the frame ids a node sends and the host's ids.

    Attributes:
        slots: per bus, the joints (indices in config order) in command-set slot order.
        node: per joint, its node id.
        bus_of: per joint, the index of its bus.
        host_ids: the ids of the frames a host sends (NODE_CONTROL, SYNC, the commands).
    """

    def __init__(self, config: HalConfig, codec: Codec) -> None:
        can = config.backend.section_as(CanBackend)
        names = config.joint_names
        self.names = names
        self.slots = [np.array([names.index(j) for j in b.joints]) for b in can.buses]
        self.node = np.array([can.node_ids[j] for j in names])
        self.bus_of = np.zeros(len(names), dtype=np.int64)
        for b, slots in enumerate(self.slots):
            self.bus_of[slots] = b
        self._joint_at = {(int(self.bus_of[j]), int(self.node[j])): j for j in range(len(names))}
        self._joint_of_id = {  # (bus, frame id) -> joint, for frames that do not decode
            (b, codec.frame_id(m, node)): j
            for (b, node), j in self._joint_at.items()
            for m in ("STATUS", "HEARTBEAT")
        }
        self.host_ids = codec.frame_ids(
            "NODE_CONTROL", "SYNC", "COMMAND_TORQUE", "COMMAND_POSITION"
        )
        self._specs = [str(s) for s in bus_specs(can)]
        self._rates = f"{can.bitrate}/{can.data_bitrate}"

    @property
    def n_buses(self) -> int:
        return len(self.slots)

    def joint_at(self, bus: int, node: int) -> int | None:
        """The joint of node `node` on bus `bus`; None if no joint of the config is there."""
        return self._joint_at.get((bus, node))

    def joint_of_id(self, bus: int, frame_id: int) -> int | None:
        """The joint whose STATUS or HEARTBEAT has this id on this bus, if any."""
        return self._joint_of_id.get((bus, frame_id))

    def spec(self, bus: int) -> str:
        """The bus in words: `bus 0 (socketcan can0)`."""
        return self._specs[bus]

    def where(self, j: int) -> str:
        """Joint `j` in words: its name, node and bus."""
        return f"{self.names[j]} (node {self.node[j]} on {self.spec(int(self.bus_of[j]))})"

    def advice(self) -> str:
        """What to check when a bus fails."""
        return (
            "check the cabling, the 120 ohm termination at both ends, and that every node runs "
            f"at {self._rates} bit/s (CAN FD); then clear_fault()"
        )
