"""The links between host and controller: a packet each way over UDP, TCP and a
pseudo-terminal (serial, through pyserial), the stream framer resyncing after a truncated or
corrupted packet, and each link serving one host."""

from __future__ import annotations

import os
import socket
import time

import pytest

from torobo.hal.master_controller.codec import PacketCodec
from torobo.hal.master_controller.errors import LinkError
from torobo.hal.master_controller.messages import CommandPacket, JointCommand, JointOrder
from torobo.hal.master_controller.transport import (
    HOST_RELEASE_S,
    Framer,
    Link,
    LinkSpec,
    open_link,
    serve_link,
)

CODEC = PacketCodec(2)


def _command(stamp: int) -> bytes:
    entries = (JointCommand(JointOrder.POSITION, (0.1 * stamp,)), JointCommand())
    return CODEC.encode_command(CommandPacket(stamp, entries))


@pytest.mark.parametrize("transport", ["udp", "tcp", "serial"])
def test_packets_cross_every_link(tmp_path, transport):
    """Twenty packets each way over loopback UDP, TCP or a pseudo-terminal arrive whole and
    in order."""
    spec = LinkSpec("left_arm", transport, "127.0.0.1", 0, str(tmp_path / "pty"))
    server = serve_link(spec, CODEC.command_size, CODEC.check)
    host = open_link(server.spec, CODEC.command_size, CODEC.check)
    try:
        for k in range(20):
            host.send(_command(k))
            got = server.recv(2.0)
            assert CODEC.decode_command(got).timestamp == k
            server.send(_command(100 + k))
            assert CODEC.decode_command(host.recv(2.0)).timestamp == 100 + k
    finally:
        host.close()
        server.close()
    assert not (tmp_path / "pty").exists()  # the device path goes with the link


def test_the_framer_resyncs_after_a_truncated_and_a_corrupted_packet():
    """In a byte stream, a packet cut short and one with a flipped bit are given up; the
    packets after them come through."""
    framer = Framer(CODEC.command_size, CODEC.check)
    bad = bytearray(_command(2))
    bad[15] ^= 0x40
    framer.push(b"\x00\x01" + _command(1)[:30] + _command(3) + bytes(bad) + _command(4))
    got = []
    while (packet := framer.pop()) is not None:
        got.append(CODEC.decode_command(packet).timestamp)
    assert got == [3, 4]
    assert framer.rejected >= 2


def test_a_link_that_cannot_open_says_where():
    """TCP to a closed port and a missing serial device: LinkError naming the link."""
    with pytest.raises(LinkError, match=r"cannot connect to left_arm \(tcp 127.0.0.1:1\)"):
        open_link(LinkSpec("left_arm", "tcp", "127.0.0.1", 1), 10, CODEC.check, timeout=0.5)
    with pytest.raises(LinkError, match=r"cannot open left_arm \(serial /nonexistent/tty"):
        open_link(LinkSpec("left_arm", "serial", device="/nonexistent/tty"), 10, CODEC.check)


def _serve_serial(path) -> Link:
    return serve_link(LinkSpec("left_arm", "serial", device=str(path)), 10, CODEC.check)


@pytest.mark.parametrize("kind", ["file", "folder", "link elsewhere"])
def test_a_device_path_that_is_not_ours_is_refused_and_kept(tmp_path, kind):
    """Serving a serial line at a path that holds a file, a folder or a link that is not to a
    pseudo-terminal raises LinkError naming the path, and leaves it as it was."""
    path = tmp_path / "ttyUSB0"
    if kind == "file":
        path.write_text("the user's notes")
    elif kind == "folder":
        path.mkdir()
    else:
        path.symlink_to(tmp_path / "notes.txt")
    with pytest.raises(LinkError) as err:
        _serve_serial(path)
    assert str(err.value) == (
        f"cannot serve left_arm (serial {path} at 3000000 baud): {path} exists and is not a "
        "pseudo-terminal link a device made; the virtual controller does not replace it: give "
        "its `device:` a free path"
    )
    assert os.path.lexists(path)
    if kind == "file":
        assert path.read_text() == "the user's notes"
    elif kind == "link elsewhere":
        assert os.readlink(path) == str(tmp_path / "notes.txt")


def test_a_stale_pty_link_is_replaced_and_only_our_own_link_is_removed(tmp_path):
    """A link to a pseudo-terminal left by a device that did not close is replaced; at close
    the device removes its own link, but not a file put at the path since."""
    path = tmp_path / "pty"
    first = _serve_serial(path)
    stale = os.readlink(path)
    second = _serve_serial(path)  # as after a crash of the first device
    assert os.readlink(path) != stale
    second.close()
    assert not os.path.lexists(path)
    path.write_text("put here meanwhile")
    first.close()
    assert path.read_text() == "put here meanwhile"


def _client(spec: LinkSpec):
    return open_link(spec, CODEC.command_size, CODEC.check)


@pytest.mark.parametrize("transport", ["udp", "tcp"])
def test_a_served_link_serves_the_first_host_only(transport):
    """Device side: the first host to send (UDP) or connect (TCP) is served; a second local
    sender's packets (UDP) or connection (TCP) are refused and counted, and it gets no answer.
    Once the first host has been silent for HOST_RELEASE_S (or closed its connection), the
    next host is served in a new session."""
    server = serve_link(LinkSpec("left_arm", transport), CODEC.command_size, CODEC.check)
    first = _client(server.spec)
    try:
        first.send(_command(1))
        assert CODEC.decode_command(server.recv(2.0)).timestamp == 1
        assert server.session == 1
        second = _client(server.spec)
        if transport == "tcp":
            assert server.recv(0.2) is None  # the connection is accepted and closed at once
            with pytest.raises(LinkError, match="closed the connection"):
                second.recv(2.0)
        else:
            second.send(_command(2))
        first.send(_command(3))
        assert CODEC.decode_command(server.recv(2.0)).timestamp == 3  # the second's: dropped
        assert server.foreign == 1
        server.send(_command(103))
        assert CODEC.decode_command(first.recv(2.0)).timestamp == 103  # answers the first
        if transport == "udp":
            assert second.recv(0.1) is None
        second.close()
        if transport == "tcp":
            first.close()
        else:
            # the first host goes silent: it sends nothing more, so a slow machine only waits
            # longer past its last packet
            time.sleep(HOST_RELEASE_S + 0.1)
        third = _client(server.spec)
        third.send(_command(4))
        assert CODEC.decode_command(server.recv(2.0)).timestamp == 4
        assert server.session == 2
        server.send(_command(104))
        assert CODEC.decode_command(third.recv(2.0)).timestamp == 104
        third.close()
    finally:
        first.close()
        server.close()


def test_the_hosts_udp_link_takes_the_controllers_datagrams_only():
    """Host side: a datagram sent to the host's UDP port from another local port than the
    controller's never reaches the host (its socket is connected to the controller)."""
    server = serve_link(LinkSpec("left_arm", "udp"), CODEC.command_size, CODEC.check)
    host = _client(server.spec)
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        host.send(_command(1))
        server.recv(2.0)
        other.sendto(_command(666), host._sock.getsockname())
        server.send(_command(101))
        assert CODEC.decode_command(host.recv(2.0)).timestamp == 101
        assert host.recv(0.1) is None
    finally:
        other.close()
        host.close()
        server.close()
