"""The tests' network guard (tests/loopback_only/): a socket call to anything but this machine
is refused before a packet leaves, in the test process and in its child processes, and a
refused call fails the test even when the code that made it caught the error. The calls are
raised as audit events (`sys.audit`), so not even a refused packet is ever attempted."""

from __future__ import annotations

import socket
import subprocess
import sys

import pytest

from tests.loopback_only import sitecustomize as loopback_only

OFF_MACHINE = [
    ("socket.connect", (None, ("192.0.2.1", 80))),
    ("socket.sendto", (None, ("2001:db8::1", 9, 0, 0))),
    ("socket.bind", (None, ("0.0.0.0", 43113))),  # every interface: reachable from the LAN
    ("socket.bind", (None, ("", 43113))),
    ("socket.getaddrinfo", ("example.org", 80, 0, 0, 0)),
]
ON_MACHINE = [
    ("socket.connect", (None, ("127.0.0.1", 80))),
    ("socket.sendto", (None, ("127.0.0.5", 9))),
    ("socket.sendto", (None, ("::1", 9, 0, 0))),
    ("socket.bind", (None, ("localhost", 0))),
    ("socket.connect", (None, "/tmp/some.sock")),
    ("socket.bind", (None, (0, 0))),  # netlink
    ("socket.getaddrinfo", ("127.0.0.1", 80, 0, 0, 0)),
]


@pytest.mark.parametrize(("event", "args"), OFF_MACHINE)
def test_off_machine_addresses_are_refused(event, args):
    """Addresses past this machine (any address that is not loopback, a group address
    included: the rule has no special case for one) and binds to every interface (the
    classification alone: no socket is made)."""
    assert not loopback_only.address_allowed(event, args)


@pytest.mark.parametrize(("event", "args"), ON_MACHINE)
def test_loopback_and_unix_sockets_are_allowed(event, args):
    """127.0.0.0/8, ::1, localhost, Unix socket paths and netlink."""
    assert loopback_only.address_allowed(event, args)


def test_the_guard_is_installed_in_this_process():
    """A connect to a non-loopback address raises before it is made, and is recorded; a real
    loopback socket works."""
    before = len(loopback_only.VIOLATIONS)
    with pytest.raises(loopback_only.NonLoopbackTrafficError, match=r"refused socket\.connect"):
        sys.audit("socket.connect", None, ("192.0.2.1", 80))
    assert len(loopback_only.VIOLATIONS) == before + 1
    del loopback_only.VIOLATIONS[before:]  # this test's own refusal must not fail it
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        s.sendto(b"x", s.getsockname())
        assert s.recv(1) == b"x"


def test_the_guard_is_installed_in_child_processes():
    """A Python child of the tests (as `torobo device` is) refuses the same calls."""
    code = "import sys; sys.audit('socket.connect', None, ('192.0.2.1', 80))"
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert child.returncode != 0
    assert "NonLoopbackTrafficError" in child.stderr
