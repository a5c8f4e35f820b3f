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
from torobo.hal.backends import BACKENDS, backend_entry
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
    virtual = backend_entry(config).device
    if virtual is None:
        with_one = " or ".join(f"`{n}`" for n, b in BACKENDS.items() if b.device is not None)
        raise ConfigError(
            f"{config.path}: backend.type: `torobo device` needs a {with_one} robot"
        )
    virtual.check_remote(config)
    from torobo.build import build_virtual_device  # deferred: loads the simulation

    device = build_virtual_device(config)
    return _serve((device, lambda: virtual.banner(config, device)), args.duration)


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
