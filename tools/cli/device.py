"""`torobo device CONFIG`: run the virtual Torobo (simulated joint controllers) on the CAN buses
of a robot YAML, for a host in another process (`backend.can.interface: udp_loopback` on this
machine, or socketcan on a vcan or real bus). Stops on Ctrl-C, SIGTERM or after `--duration`."""

from __future__ import annotations

import argparse
import signal
import threading

from torobo.config import load_robot_config
from torobo.hal.errors import ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "device", help="run the virtual Torobo on the CAN buses of a robot YAML (docs/can.md)"
    )
    p.add_argument("config", help="robot YAML with `backend.type: can`")
    p.add_argument(
        "--duration", type=float, default=None, help="stop after this many s (default: never)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    config = load_robot_config(args.config)
    can = config.backend.can
    if config.backend.type != "can":
        raise ConfigError(f"{config.path}: backend.type: `torobo device` needs a `can` robot")
    if can.interface == "virtual":
        raise ConfigError(
            f"{config.path}: backend.can.interface: a `virtual` bus lives inside one process; "
            "use `udp_loopback` (or socketcan) to reach the device from another process, or "
            "`device: virtual` to run it inside the host"
        )
    from torobo.hal.factory import make_virtual_torobo  # deferred: loads the simulation

    device = make_virtual_torobo(config)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    device.start()
    buses = ", ".join(
        f"{b.channel}" + (f":{can.udp_port + i}" if can.interface == "udp_multicast" else "")
        for i, b in enumerate(can.buses)
    )
    print(
        f"virtual Torobo: {len(config.joints)} joint controllers on {can.interface} {buses}, "
        f"{can.pacing}, watchdog {1e3 * can.watchdog_timeout:g} ms; Ctrl-C to stop",
        flush=True,
    )
    try:
        stop.wait(args.duration)
    except KeyboardInterrupt:
        pass
    finally:
        device.stop()
    print(f"virtual Torobo stopped at device time {device.time:.3f} s", flush=True)
    return 0
