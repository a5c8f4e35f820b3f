"""The CAN arrangement of a robot YAML (`backend.can`) checked against the robot: every joint
on one bus with a node id, a watchdog longer than two control periods, at most 50 ms of missed
statuses, and no bus busier than `max_bus_load` in the worst case (`bandwidth.py`); docs/can.md
tabulates the bundled robot's numbers. `torobo.config` runs the check when it loads a CAN
robot's YAML.
"""

from __future__ import annotations

from torobo.hal.can.bandwidth import BusLoad, bus_load
from torobo.hal.can.codec import Codec
from torobo.hal.config import CanBackend, HalConfig
from torobo.schema import check_missed_status


def check_arrangement(config: HalConfig) -> None:
    """Every joint on one bus with a node id of its own, a watchdog that outlasts two control
    periods, at most 50 ms of missed statuses, and no bus over its load.

    Raises:
        ValueError: naming the key of the first problem and what to change.
    """
    can = config.backend.section_as(CanBackend)
    names = set(config.joints)
    where: dict[str, int] = {}
    for i, bus in enumerate(can.buses):
        for j in bus.joints:
            if j not in names:
                raise ValueError(f"backend.can.buses[{i}].joints: `{j}` is not in joints")
            if j in where:
                raise ValueError(
                    f"backend.can.buses[{i}].joints: `{j}` is already on buses[{where[j]}]"
                )
            where[j] = i
    unplaced = [j for j in config.joints if j not in where]
    if unplaced:
        raise ValueError(f"backend.can.buses: no bus for {', '.join(unplaced)}")
    missing = [j for j in config.joints if j not in can.node_ids]
    if missing:
        raise ValueError(f"backend.can.node_ids: no node id for {', '.join(missing)}")
    unknown = sorted(set(can.node_ids) - names)
    if unknown:
        raise ValueError(f"backend.can.node_ids: unknown joint(s) {', '.join(unknown)}")
    owner: dict[int, str] = {}
    for j, node in can.node_ids.items():
        if node in owner:
            raise ValueError(f"backend.can.node_ids: id {node} is given to {owner[node]} and {j}")
        owner[node] = j
    period = 1.0 / config.control.rate_hz
    if can.watchdog_timeout < 2 * period:
        raise ValueError(
            f"backend.can.watchdog_timeout {can.watchdog_timeout} s is shorter than two control "
            f"periods ({2 * period:g} s): the device would hold between two commands"
        )
    check_missed_status("backend.can.max_missed_status", can.max_missed_status, 1.0 / period)
    for i, (bus, load) in enumerate(zip(can.buses, bus_loads(config), strict=True)):
        if load.load > can.max_bus_load:
            raise ValueError(
                f"backend.can.buses[{i}] ({bus.channel}): {len(bus.joints)} joints at "
                f"{config.control.rate_hz:g} Hz need {100 * load.load:.1f}% of the bus (worst "
                f"case at {can.bitrate}/{can.data_bitrate} bit/s), above max_bus_load "
                f"{100 * can.max_bus_load:g}%: put fewer joints on it, add a bus, or raise "
                "data_bitrate"
            )


def bus_loads(config: HalConfig) -> list[BusLoad]:
    """The worst-case load of every bus of a CAN config, in the order of `backend.can.buses`.

    Raises:
        ValueError: a bus with more joints than a command frame carries.
    """
    can, codec = config.backend.section_as(CanBackend), Codec()
    loads = []
    for i, bus in enumerate(can.buses):
        if len(bus.joints) > codec.max_slots:
            raise ValueError(
                f"backend.can.buses[{i}]: {len(bus.joints)} joints, but a command frame "
                f"carries at most {codec.max_slots}: split them over more buses"
            )
        loads.append(
            bus_load(
                len(bus.joints),
                config.control.rate_hz,
                can.heartbeat_hz,
                can.bitrate,
                can.data_bitrate,
                codec,
            )
        )
    return loads
