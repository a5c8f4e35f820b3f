"""Which joints each master controller owns, in its packets' order, and the codec of its
packets (one entry per joint it owns)."""

from __future__ import annotations

import numpy as np

from torobo.hal.config import HalConfig, MasterControllerBackend
from torobo.hal.master_controller.codec import PacketCodec
from torobo.hal.master_controller.messages import CommandPacket, JointCommand, JointOrder
from torobo.hal.master_controller.transport import LinkSpec


class ControllerMap:
    """The controllers of `backend.master_controller` (config order) and their joints.

    Args:
        config: the validated robot config with a `backend.master_controller` section.

    Attributes:
        names: the controllers' names.
        slots: per controller, its joints (indices in config order) in packet order.
        codecs: per controller, the codec of its packets.
        joints: per controller, its joints' names.
    """

    def __init__(self, config: HalConfig) -> None:
        mc = config.backend.section_as(MasterControllerBackend)
        names = config.joint_names
        self.names = tuple(c.name for c in mc.controllers)
        self.slots = [np.array([names.index(j) for j in c.joints]) for c in mc.controllers]
        self.codecs = [PacketCodec(len(c.joints)) for c in mc.controllers]
        self.joints = [tuple(c.joints) for c in mc.controllers]

    def __len__(self) -> int:
        return len(self.slots)

    def encode(self, c: int, joints: tuple[JointCommand, ...], stamp: int) -> bytes:
        """The packet to controller `c` stamped `stamp`: its joints' entries (none given: an
        empty entry each, a packet that only asks for a status)."""
        packet = CommandPacket(stamp, joints or tuple(JointCommand() for _ in self.slots[c]))
        return self.codecs[c].encode_command(packet)

    def every(self, order: JointOrder, values=(0.0,)) -> list[tuple[JointCommand, ...]]:
        """The same entry for every joint of every controller."""
        return [self.all(c, order, values) for c in range(len(self))]

    def all(self, c: int, order: JointOrder, values=(0.0,)) -> tuple[JointCommand, ...]:
        """The same entry for every joint of controller `c`."""
        return tuple(JointCommand(order, tuple(values)) for _ in self.slots[c])

    def each(
        self, c: int, order: JointOrder, values: np.ndarray, first: float | None = None
    ) -> tuple[JointCommand, ...]:
        """One entry per joint of controller `c`, its value from `values` (config order);
        `first` goes before it (a parameter number)."""
        return tuple(
            JointCommand(order, (float(values[j]),) if first is None else (first, float(values[j])))
            for j in self.slots[c]
        )


def advice(spec: LinkSpec) -> str:
    """What to check when the controller at `spec` does not answer."""
    if spec.transport == "serial":
        return (
            f"is the controller powered, the USB cable in and {spec.device} the right "
            f"device at {spec.baud_rate} baud (or `torobo device` running)?"
        )
    return (
        f"is the controller powered, {spec.address}:{spec.port} right and reachable (or "
        "`torobo device` running)?"
    )
