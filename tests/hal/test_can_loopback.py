"""udp_loopback (torobo_hal/can/loopback.py): python-can frames between participants of a bus
over 127.0.0.1 only: every other participant gets every frame, in order; late joiners and
leavers; registrations of dead processes removed; malformed datagrams dropped."""

from __future__ import annotations

import socket
import subprocess
import sys
import uuid

import can
import pytest

from torobo.hal.can.loopback import HOST, LoopbackBus, decode, encode


@pytest.fixture
def channel():
    return f"test_{uuid.uuid4().hex[:8]}"


def _frame(i: int) -> can.Message:
    return can.Message(
        arbitration_id=0x100 + i,
        data=bytes(range(i % 64)),
        is_fd=True,
        bitrate_switch=True,
        is_extended_id=False,
    )


def _same(a: can.Message, b: can.Message) -> bool:
    return a.equals(b, timestamp_delta=None, check_channel=False, check_direction=False)


def test_every_other_participant_gets_every_frame_in_order(channel, tmp_path):
    """Three on a bus: a frame from one reaches the other two, in order; not the sender; a
    bus of another name sees nothing."""
    a, b, c = (LoopbackBus(channel, folder=tmp_path) for _ in range(3))
    other = LoopbackBus(channel + "_other", folder=tmp_path)
    try:
        frames = [_frame(i) for i in range(100)]
        for f in frames:
            a.send(f)
        for rx in (b, c):
            got = [rx.recv(1.0) for _ in frames]
            assert all(_same(f, g) for f, g in zip(frames, got, strict=True))
        assert a.recv(0.05) is None
        assert other.recv(0.05) is None
    finally:
        for bus in (a, b, c, other):
            bus.shutdown()


def test_late_joiner_and_leaver(channel, tmp_path):
    """A participant that joins later is reached (the others learn of it); one that left is
    no longer sent to, and its registration is gone."""
    a = LoopbackBus(channel, folder=tmp_path)
    b = LoopbackBus(channel, folder=tmp_path)
    try:
        late = LoopbackBus(channel, folder=tmp_path)
        a.send(_frame(1))
        assert _same(late.recv(1.0), _frame(1))
        assert _same(b.recv(1.0), _frame(1))
        late.shutdown()
        late.shutdown()  # twice is fine
        a.send(_frame(2))
        assert _same(b.recv(1.0), _frame(2))
        assert sorted(p.name for p in (tmp_path / channel).iterdir()) == sorted(
            str(x._port) for x in (a, b)
        )
    finally:
        a.shutdown()
        b.shutdown()


def test_registrations_of_dead_processes_are_removed(channel, tmp_path):
    """A participant whose process died without leaving is forgotten when the folder is read."""
    code = (
        "import os, sys; from torobo.hal.can.loopback import LoopbackBus; "
        f"bus = LoopbackBus({channel!r}, folder=sys.argv[1]); os._exit(0)"
    )
    subprocess.run([sys.executable, "-c", code, str(tmp_path)], check=True)
    assert len(list((tmp_path / channel).iterdir())) == 1
    bus = LoopbackBus(channel, folder=tmp_path)
    try:
        assert [p.name for p in (tmp_path / channel).iterdir()] == [str(bus._port)]
    finally:
        bus.shutdown()


def test_files_in_the_bus_folder_that_are_no_registration_are_kept(channel, tmp_path):
    """Only registrations (a port's name, a process id in it) of ended processes are removed
    from the bus's folder: a file named like a port that holds no process id, or other text,
    is left alone."""
    folder = tmp_path / channel
    folder.mkdir()
    (folder / "4242").write_text("")
    (folder / "4243").write_text("0")
    (folder / "4244").write_text("the user's notes")
    bus = LoopbackBus(channel, folder=tmp_path)
    try:
        kept = {p.name: p.read_text() for p in folder.iterdir() if p.name != str(bus._port)}
    finally:
        bus.shutdown()
    assert kept == {"4242": "", "4243": "0", "4244": "the user's notes"}


def test_malformed_datagrams_are_dropped_and_counted(channel, tmp_path):
    """Datagrams that do not fit the format (short, wrong length, bad flags, an 11-bit id
    past 0x7FF) are dropped; the next good frame still arrives."""
    bus = LoopbackBus(channel, folder=tmp_path)
    try:
        good = encode(_frame(5))
        bad = [b"\x01\x02", good[:-1], good[:12] + b"\xff" + good[13:], encode(_frame(5))]
        bad[3] = bad[3][:8] + (0x800).to_bytes(4, "little") + bad[3][12:]
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for d in [*bad, good]:
                s.sendto(d, (HOST, bus._port))
        assert _same(bus.recv(1.0), _frame(5))
        assert bus.bad_datagrams == 4
    finally:
        bus.shutdown()


def test_round_trip_of_every_field():
    """encode/decode keep id, data, dlc and every flag; error frames too."""
    for msg in (
        _frame(32),
        can.Message(arbitration_id=0x40, is_error_frame=True, dlc=8),
        can.Message(arbitration_id=0x1ABCDE, data=b"\x01\x02", is_extended_id=True),
        can.Message(arbitration_id=0x7FF, is_remote_frame=True, dlc=4, is_extended_id=False),
    ):
        assert _same(decode(encode(msg), "x"), msg)


def test_bad_channel_names_are_refused(tmp_path):
    """A channel is a name, not a path."""
    for name in ("../x", "a/b", "", ".hidden"):
        with pytest.raises(ValueError, match="use letters, digits"):
            LoopbackBus(name, folder=tmp_path)


def test_python_can_finds_the_interface(channel):
    """Registered through the `can.interface` entry point: can.Bus opens it by name."""
    a = can.Bus(interface="udp_loopback", channel=channel)
    b = can.Bus(interface="udp_loopback", channel=channel)
    try:
        a.send(_frame(3))
        assert _same(b.recv(1.0), _frame(3))
        assert isinstance(a, LoopbackBus)
    finally:
        a.shutdown()
        b.shutdown()
