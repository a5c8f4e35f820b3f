"""Loopback only: every socket the tests' Python processes bind, connect or send to must be on
this machine (127.0.0.0/8, ::1, or a Unix socket); anything else is refused before a packet
leaves, and recorded.

tests/conftest.py installs this in the test process and puts this folder first on the
PYTHONPATH of every child process (the virtual Torobo of `torobo device`, a host killed in a
test), where Python imports it at start-up as `sitecustomize`. It uses Python's audit hooks
(PEP 578), which cannot be removed once added, so no later code can switch the check off.
"""

from __future__ import annotations

import ipaddress
import os
import sys

EVENTS = {"socket.bind", "socket.connect", "socket.sendto", "socket.sendmsg", "socket.getaddrinfo"}
VIOLATIONS: list[str] = []
"""What was refused in this process, in words."""


class NonLoopbackTrafficError(RuntimeError):
    """A socket call that would reach past this machine."""


def is_loopback(host: object) -> bool:
    """Whether `host` names this machine: 127.0.0.0/8, ::1 or `localhost`."""
    if host is None:
        return True  # getaddrinfo(None, port): the local host
    if isinstance(host, bytes):
        host = host.decode("ascii", "replace")
    if not isinstance(host, str):
        return False
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.split("%")[0]).is_loopback
    except ValueError:
        return False


def address_allowed(event: str, args: tuple) -> bool:
    """Whether one audited socket call stays on this machine."""
    if event == "socket.getaddrinfo":
        return is_loopback(args[0])  # a name to resolve would ask a DNS server
    address = args[1] if len(args) > 1 else None
    if address is None or isinstance(address, str | bytes):
        return True  # sendmsg on a connected socket, or a Unix socket path
    if isinstance(address, tuple) and address and isinstance(address[0], int):
        return True  # netlink (pid, groups): the kernel of this machine
    host = address[0] if isinstance(address, tuple) and address else address
    return is_loopback(host)


def _hook(event: str, args: tuple) -> None:
    if event in EVENTS and not address_allowed(event, args):
        what = f"{event} {args[0] if event == 'socket.getaddrinfo' else args[1:]!r}"
        VIOLATIONS.append(what)
        raise NonLoopbackTrafficError(f"the tests talk only to this machine; refused {what}")


def install() -> None:
    """Add the audit hook to this process (once)."""
    if not getattr(sys, "_torobo_loopback_only", False):
        sys.addaudithook(_hook)
        sys._torobo_loopback_only = True


if os.environ.get("TOROBO_LOOPBACK_ONLY") == "1":
    install()
