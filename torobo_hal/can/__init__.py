"""The CAN backend: the robot's joint controllers over CAN FD (python-can), and the virtual
Torobo device that answers as they do, backed by the MuJoCo simulation (docs/can.md).

Modules, one per concern: `torobo.dbc` + `codec.py` (the protocol: the one place to swap for
the vendor's), `messages.py` (frames as plain data), `transport.py` (buses), `bandwidth.py`
(bus load), `arrangement.py` (the robot YAML's buses checked), `backend.py` (`CanRobot`, the
host side), `device.py` (`VirtualTorobo`, given its simulation by `torobo.hal.backends`).
"""

from torobo.hal.can.arrangement import bus_loads, check_arrangement
from torobo.hal.can.backend import CanRobot, CanStats
from torobo.hal.can.codec import Codec
from torobo.hal.can.device import VirtualTorobo
from torobo.hal.can.errors import BusError, CanError, DeviceNotReadyError, ProtocolError

__all__ = [
    "BusError",
    "CanError",
    "CanRobot",
    "CanStats",
    "Codec",
    "DeviceNotReadyError",
    "ProtocolError",
    "VirtualTorobo",
    "bus_loads",
    "check_arrangement",
]
