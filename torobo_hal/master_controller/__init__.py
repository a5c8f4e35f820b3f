"""The master-controller backend: the stock Torobo's host interface (one master controller
per limb group over UDP, TCP or USB serial), and the virtual master controllers that answer
as they do, backed by the MuJoCo simulation (docs/master-controller.md).

Modules, one per concern: `protocol.py` (the packet layout as one table, the unverified
details in one table), `crc.py`, `codec.py` (packets <-> bytes), `messages.py` (packets as
plain data), `transport.py` (links), `trajectory.py` (via-point trajectories), `backend.py`
(`MasterControllerRobot`, the host side), `device.py` (`VirtualMasterControllers`, given its
simulation and its force-following law by its builder).
"""

from torobo.hal.master_controller.backend import (
    MasterControllerRobot,
    MasterControllerStats,
    describe_errors,
)
from torobo.hal.master_controller.codec import PacketCodec
from torobo.hal.master_controller.device import ForceFollowing, VirtualMasterControllers
from torobo.hal.master_controller.errors import (
    LinkError,
    MasterControllerError,
    NotConfirmedError,
    PacketError,
)
from torobo.hal.master_controller.protocol import UNVERIFIED

__all__ = [
    "UNVERIFIED",
    "ForceFollowing",
    "LinkError",
    "MasterControllerError",
    "MasterControllerRobot",
    "MasterControllerStats",
    "NotConfirmedError",
    "PacketCodec",
    "PacketError",
    "VirtualMasterControllers",
    "describe_errors",
]
