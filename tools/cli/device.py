"""`torobo device CONFIG`: run the virtual Torobo of a robot YAML for a host in another
process: the simulated joint controllers on its CAN buses (`backend.can.interface:
udp_loopback` on this machine, or socketcan on a vcan or real bus), or the virtual master
controllers on its loopback ports or pseudo-terminals (`backend.type: master_controller`).
Stops on Ctrl-C, SIGTERM or after `--duration`."""

from __future__ import annotations

import argparse
import signal
import threading

from torobo.config import load_robot_config
from torobo.hal.errors import ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "device", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("config", help="robot YAML with `backend.type: can` or `master_controller`")
    p.add_argument(
        "--duration", type=float, default=None, help="stop after this time [s]; default: never"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    config = load_robot_config(args.config)
    if config.backend.type == "master_controller":
        return _serve(_master_controllers(config), args.duration)
    can = config.backend.can
    if config.backend.type != "can":
        raise ConfigError(
            f"{config.path}: backend.type: `torobo device` needs a `can` or "
            "`master_controller` robot"
        )
    assert can is not None  # the config requires the section of its type
    if can.interface == "virtual":
        raise ConfigError(
            f"{config.path}: backend.can.interface: a `virtual` bus lives inside one process; "
            "use `udp_loopback` (or socketcan) to reach the device from another process, or "
            "`device: virtual` to run it inside the host"
        )
    from torobo.hal.factory import make_virtual_torobo  # deferred: loads the simulation

    device = make_virtual_torobo(config)
    buses = ", ".join(
        f"{b.channel}" + (f":{can.udp_port + i}" if can.interface == "udp_multicast" else "")
        for i, b in enumerate(can.buses)
    )

    def started() -> str:
        return (
            f"virtual Torobo: {len(config.joints)} joint controllers on {can.interface} "
            f"{buses}, {can.pacing}, watchdog {1e3 * can.watchdog_timeout:g} ms; Ctrl-C to stop"
        )

    return _serve((device, started), args.duration)


def _master_controllers(config):
    mc = config.backend.master_controller
    if mc.device == "virtual":
        raise ConfigError(
            f"{config.path}: backend.master_controller.device: `virtual` starts the "
            "controllers inside the host; for a host in another process set `external`"
        )
    from torobo.build import build_virtual_master_controllers  # deferred: the simulation

    device = build_virtual_master_controllers(config)

    def started() -> str:
        links = "; ".join(str(link.spec) for link in device.links)
        return (
            f"virtual master controllers: {links}; {mc.pacing}, {mc.device_rate_hz:g} Hz, "
            f"watchdog {1e3 * mc.watchdog_timeout:g} ms; Ctrl-C to stop"
        )

    return device, started


def _serve(device_and_banner, duration: float | None) -> int:
    """Start the device, print its banner, serve until stopped."""
    device, banner = device_and_banner
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    device.start()
    print(banner(), flush=True)
    try:
        stop.wait(duration)
    except KeyboardInterrupt:
        pass
    finally:
        device.stop()
    print(f"virtual Torobo stopped at device time {device.time:.3f} s", flush=True)
    return 0
