"""The master-controller backend: the stock Torobo's host interface (one master controller
per limb group over UDP, TCP or USB serial), and the virtual master controllers that answer
as they do, backed by the MuJoCo simulation (docs/master-controller.md).

Modules, one per concern: `protocol.py` (the packet layout as one table, the unverified
details in one table), `crc.py`, `codec.py` (packets <-> bytes), `messages.py` (packets as
plain data), `transport.py` (links), `trajectory.py` (via-point trajectories), `backend.py`
(`MasterControllerRobot`, the host side), `device.py` (`VirtualMasterControllers`, given its
simulation and its force-following law by its builder).

Their parts: of the host, `controller_map.py` (which joints each controller owns, also the
device's), `references.py` (commands clipped to references), `host_stamps.py` (the host's
timestamps), `activation.py` (what activation sets), `status_receiver.py` (the status
answering a packet), `status_check.py` (what is wrong in it), `tick_statuses.py` (a tick's
statuses), `readings.py` (the joint state taken) and `stats.py`; of the device,
`joint_drives.py` (the joints' drive state and orders), `joint_parameters.py` (their parameter
table and registers), `drive_law.py` (the torque of a period), `packet_order.py` (resends,
replays), `lockstep_gate.py` (the shared lockstep physics), `status_report.py` and
`device_stats.py`.
"""

from torobo.hal.master_controller.backend import MasterControllerRobot
from torobo.hal.master_controller.codec import PacketCodec
from torobo.hal.master_controller.device import ForceFollowing, VirtualMasterControllers
from torobo.hal.master_controller.errors import (
    LinkError,
    MasterControllerError,
    NotConfirmedError,
    PacketError,
)
from torobo.hal.master_controller.protocol import UNVERIFIED
from torobo.hal.master_controller.stats import MasterControllerStats
from torobo.hal.master_controller.status_check import describe_errors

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
