"""The CAN backend: the robot's joint controllers over CAN FD (python-can), and the virtual
Torobo device that answers as they do, backed by the MuJoCo simulation (docs/can.md).

Modules, one per concern: `torobo.dbc` + `codec.py` (the protocol: the one place to swap for
the vendor's), `messages.py` (frames as plain data), `transport.py` (buses), `bandwidth.py`
(bus load), `arrangement.py` (the robot YAML's buses checked), `backend.py` (`CanRobot`, the
host side), `device.py` (`VirtualTorobo`, given its simulation by `torobo.hal.backends`).

Their parts: `bus_map.py` (where each joint is on the buses, for host and device alike); of
the host, `command_limits.py`, `inbox.py` (frames in, sorted), `node_tracker.py` (the nodes'
own reports), `device_clock.py` (device time unwrapped), `statuses.py` (a request's statuses
collected and checked) and `stats.py`; of the device, `joint_controllers.py` (each node's
state machine and servo law), `request_sequence.py` (the order of the host's requests),
`node_frames.py` (the frames the nodes send) and `device_stats.py`.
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
