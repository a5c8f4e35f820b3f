"""How frames move: the robot's CAN buses opened with python-can from the YAML, frames in and
out by bus index. Knows nothing of what a frame means (that is `codec.py`).

Interfaces (`backend.can.interface`):

- `virtual`: python-can's in-process bus; every bus instance on a channel sees the frames the
  others send. Host and virtual device in one process.
- `socketcan`: a CAN FD adapter on Linux (`can0`, ...), set up with `ip link` (docs/can.md).
- `udp_loopback`: between processes of this machine, over 127.0.0.1 only (`loopback.py`,
  registered with python-can as an interface); what tests, benchmarks and `torobo device`
  use between processes.
- `udp_multicast` (opt-in, for a user's own LAN): python-can's frames as UDP multicast
  datagrams, which leave this machine on its network interface (hop limit 1: the local
  network). On Linux a multicast socket receives every group sent to its port, so bus i gets
  its own port `udp_port + i`; a socket also receives the frames it sent itself (the host
  recognises its own).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import can

from torobo.hal.can.errors import BusError
from torobo.hal.config import CanBackend


@dataclass(frozen=True)
class BusSpec:
    """One bus of the robot YAML: its index in `backend.can.buses`, the python-can interface
    and channel, and (udp_multicast) its UDP port."""

    index: int
    interface: str
    channel: str
    port: int

    def __str__(self) -> str:
        where = f"{self.channel}:{self.port}" if self.interface == "udp_multicast" else self.channel
        return f"bus {self.index} ({self.interface} {where})"


def bus_specs(can_config: CanBackend) -> list[BusSpec]:
    """The buses of a `backend.can` section, in order."""
    return [
        BusSpec(i, can_config.interface, b.channel, can_config.udp_port + i)
        for i, b in enumerate(can_config.buses)
    ]


def open_bus(spec: BusSpec) -> can.BusABC:
    """Open one bus with python-can, in CAN FD mode.

    Raises:
        BusError: the interface is missing or the channel does not open.
    """
    kwargs: dict = {"interface": spec.interface, "channel": spec.channel}
    if spec.interface == "virtual":
        kwargs["protocol"] = can.CanProtocol.CAN_FD
    elif spec.interface in ("socketcan", "udp_loopback"):
        kwargs["fd"] = True
    else:
        kwargs.update(fd=True, port=spec.port, hop_limit=1)
    try:
        return can.Bus(**kwargs)
    except (can.CanError, OSError, ValueError) as exc:
        hint = {
            "socketcan": f"is the adapter up? `ip -details link show {spec.channel}`",
            "udp_multicast": "is the channel an IPv4 multicast group such as 239.74.163.1?",
            "udp_loopback": "is the channel a name of letters, digits, `_`, `-` and `.`?",
            "virtual": "",
        }[spec.interface]
        raise BusError(f"cannot open {spec}: {exc}. {hint}".rstrip(". ")) from None


class Transport:
    """The robot's buses, opened together; frames addressed by bus index.

    Args:
        can_config: the `backend.can` section (interface, channels, UDP port).
        open_bus: opens one bus (tests pass a wrapper that injects faults).
    """

    def __init__(
        self, can_config: CanBackend, open_bus: Callable[[BusSpec], can.BusABC] = open_bus
    ) -> None:
        self.specs = bus_specs(can_config)
        self._buses: list[can.BusABC] = []
        try:
            for spec in self.specs:
                self._buses.append(open_bus(spec))
        except BaseException:
            self.close()
            raise

    @property
    def n_buses(self) -> int:
        return len(self.specs)

    def send(self, bus: int, msg: can.Message) -> None:
        """Put one frame on bus `bus`.

        Raises:
            BusError: the bus refuses the frame (bus off, interface down, closed).
        """
        try:
            self._buses[bus].send(msg)
        except (can.CanError, OSError) as exc:
            raise BusError(f"{self.specs[bus]} refused a frame: {exc}") from None

    def recv(self, bus: int, timeout: float) -> can.Message | None:
        """The next frame from bus `bus`, waiting up to `timeout` s; None if none came.

        Raises:
            BusError: the bus cannot be read (interface down, closed).
        """
        try:
            return self._buses[bus].recv(timeout=max(timeout, 0.0))
        except (can.CanError, OSError) as exc:
            raise BusError(f"{self.specs[bus]} cannot be read: {exc}") from None

    def close(self) -> None:
        """Shut every bus down. Safe to call more than once."""
        buses, self._buses = self._buses, []
        for b in buses:
            b.shutdown()
