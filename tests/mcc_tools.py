"""Test tools for the master-controller backend: the bundled robot on private links, the host
and the virtual controllers in one process (real loopback sockets or pseudo-terminals), and
link wrappers that inject faults into the packets an endpoint sends."""

from __future__ import annotations

import socket
import uuid
from collections.abc import Callable
from pathlib import Path

import yaml

from torobo.config import RobotConfig, load_robot_config
from torobo.configs import ROBOTS_DIR
from torobo.hal.master_controller.transport import Link, open_link

MCC_ROBOT = ROBOTS_DIR / "torobo_mcc.yaml"


def mcc_config(tmp_path: Path, **options) -> RobotConfig:
    """The bundled master-controller robot with the virtual controllers in this process on
    free loopback ports (port 0) or pseudo-terminals under `tmp_path`, `backend.
    master_controller` options overridden (e.g. transport="tcp"); `controller` settings in
    `controller=`."""
    raw = yaml.safe_load(MCC_ROBOT.read_text())
    section = raw["backend"]["master_controller"]
    tag = uuid.uuid4().hex[:8]
    for c in section["controllers"]:
        c["port"] = 0
        c["device"] = str(tmp_path / f"pty-{c['name']}-{tag}")
    section["device"] = "virtual"
    raw["controller"].update(options.pop("controller", {}))
    section.update(options)
    (tmp_path / "torobo.xml").write_text((ROBOTS_DIR / "torobo.xml").read_text())
    path = tmp_path / f"mcc_{tag}.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return load_robot_config(path)


Injector = Callable[[str, bytes], list[bytes]]
"""What becomes of one packet an endpoint sends to (or as) controller `name`: the packets that
go out instead ([] drops it, [d, d] sends it twice, a changed copy corrupts it)."""


class FaultyLink(Link):
    """A link whose sent packets pass through an injector first."""

    def __init__(self, inner: Link, injector: Injector) -> None:
        self._inner, self._injector = inner, injector
        self.spec = inner.spec

    @property
    def session(self) -> int:
        return self._inner.session

    @property
    def foreign(self) -> int:
        return self._inner.foreign

    def send(self, data: bytes) -> None:
        for out in self._injector(self.spec.name, data):
            self._inner.send(out)

    def recv(self, timeout: float) -> bytes | None:
        return self._inner.recv(timeout)

    def close(self) -> None:
        self._inner.close()


def faulty_host_links(injector: Injector):
    """An `open_link` for MasterControllerRobot whose links inject faults on send."""
    return lambda spec, size, check: FaultyLink(open_link(spec, size, check), injector)


class DroppableLinks:
    """An `open_link` for MasterControllerRobot over TCP that keeps the links it opens, so a
    test can drop one mid-run as a pulled cable does: `drop(name)` shuts the host's socket to
    that controller both ways, and every later send fails in the kernel (broken pipe)."""

    def __init__(self) -> None:
        self.links: dict[str, Link] = {}

    def __call__(self, spec, size, check) -> Link:
        self.links[spec.name] = link = open_link(spec, size, check)
        return link

    def drop(self, name: str) -> None:
        self.links[name]._sock.shutdown(socket.SHUT_RDWR)


class Script:
    """An injector driven by a schedule: `plan[(controller, n)]` changes the n-th packet sent
    to or by that controller since `arm()` (a function of the bytes returning the packets to
    send instead)."""

    def __init__(self) -> None:
        self.plan: dict[tuple[str, int], Callable[[bytes], list[bytes]]] = {}
        self._count: dict[str, int] = {}
        self._armed = False

    def arm(self) -> None:
        self._count, self._armed = {}, True

    def __call__(self, name: str, data: bytes) -> list[bytes]:
        if not self._armed:
            return [data]
        n = self._count.get(name, 0)
        self._count[name] = n + 1
        change = self.plan.get((name, n))
        return change(data) if change else [data]
