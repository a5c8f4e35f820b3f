"""`torobo probe CONFIG`: connect to the master controllers read-only (no servo-on, no
command that changes anything) and report packet sizes, the CRC check and each joint's
status, so that the unverified wire details can be checked before anything moves."""

from __future__ import annotations

import argparse

from torobo.config import load_robot_config
from torobo.hal.backends import require_backend


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("probe", description=__doc__)
    p.add_argument("config", help="robot YAML with `backend.type: master_controller`")
    p.add_argument("--packets", type=int, default=5, help="empty packets per controller")
    p.add_argument("--timeout", type=float, default=0.5, help="wait per answer [s]")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    config = load_robot_config(args.config)
    require_backend(config, "master_controller", "`torobo probe`")
    from torobo.hal.master_controller.probe import probe  # deferred: loads pyserial

    report = probe(config, args.packets, args.timeout)
    for controller in report:
        print("\n".join(controller.lines()))
    from torobo.hal.master_controller import UNVERIFIED

    print("still unverified (docs/hardware.md says how to check each):")
    for name, value in UNVERIFIED.items():
        print(f"  {name}: {value}")
    ok = all(c.status is not None and c.crc_ok for c in report)
    return 0 if ok else 1
