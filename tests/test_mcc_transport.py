"""The links between host and controller: a packet each way over UDP, TCP and a
pseudo-terminal (serial, through pyserial), and the stream framer resyncing after a
truncated or corrupted packet."""

from __future__ import annotations

import pytest

from torobo.hal.master_controller.codec import PacketCodec
from torobo.hal.master_controller.errors import LinkError
from torobo.hal.master_controller.messages import CommandPacket, JointCommand, JointOrder
from torobo.hal.master_controller.transport import Framer, LinkSpec, open_link, serve_link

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
