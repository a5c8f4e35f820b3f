"""`torobo probe`: look at the master controllers read-only before anything moves.

Every controller of the robot YAML gets empty packets (command code `none` for every joint:
no servo, brake or mode change) and its answers are checked byte by byte against the
protocol table: the size of a status packet for the configured joints, the header, the CRC
with the configured algorithm (and, when that fails, which common CRC-16 matches instead, in
either byte order), and each joint's status decoded. So the unverified wire details
(`protocol.UNVERIFIED`) can be checked on a real robot with its motors off.
"""

from __future__ import annotations

import struct
import time
from dataclasses import dataclass, field

from torobo.hal.config import HalConfig
from torobo.hal.master_controller.codec import PacketCodec
from torobo.hal.master_controller.crc import CATALOGUE, Crc16
from torobo.hal.master_controller.errors import LinkError, PacketError
from torobo.hal.master_controller.messages import CommandPacket, JointCommand, StatusPacket
from torobo.hal.master_controller.protocol import HEADER, UNVERIFIED
from torobo.hal.master_controller.status_check import describe_errors
from torobo.hal.master_controller.transport import LinkSpec, link_specs, open_link


@dataclass
class ControllerProbe:
    """What one controller answered.

    Args:
        spec: its link.
        joints: the joints the YAML gives it.
        command_size, status_size: packet sizes for those joints [bytes].
        received: sizes of the packets that came back [bytes].
        header_ok, crc_ok: whether they start 0xAB 0xCD and end in the configured CRC.
        crc_match: the catalogue CRC (and byte order) the packets match, if not the configured.
        status: the last status decoded, None if none did.
        problem: why nothing could be decoded, in words.
    """

    spec: LinkSpec
    joints: list[str]
    command_size: int
    status_size: int
    received: list[int] = field(default_factory=list)
    header_ok: bool = False
    crc_ok: bool = False
    crc_match: str | None = None
    status: StatusPacket | None = None
    problem: str | None = None

    def lines(self) -> list[str]:
        """The report in words."""
        out = [
            f"{self.spec}: {len(self.joints)} joints, command packet {self.command_size} bytes, "
            f"status packet {self.status_size} bytes expected"
        ]
        if not self.received:
            out.append(f"  no answer: {self.problem}")
            return out
        sizes = sorted(set(self.received))
        out.append(
            f"  received {len(self.received)} packets of {', '.join(map(str, sizes))} bytes "
            f"({'as expected' if sizes == [self.status_size] else 'NOT as expected'})"
        )
        out.append(f"  header 0xAB 0xCD: {'ok' if self.header_ok else 'NOT found'}")
        crc = UNVERIFIED.crc.name
        if self.crc_ok:
            out.append(f"  CRC {crc}: ok")
        else:
            match = f"; the packets match {self.crc_match}" if self.crc_match else ""
            out.append(f"  CRC {crc}: does NOT match{match}")
        if self.status is None:
            out.append(f"  not decoded: {self.problem}")
            return out
        s = self.status
        out.append(
            f"  controller clock {s.timestamp * UNVERIFIED.timestamp_s:.3f} s, cycle "
            f"{1e3 * s.duration:g} ms"
        )
        servo = {v: k for k, v in UNVERIFIED.system_modes.items()}
        modes = {v: k for k, v in UNVERIFIED.control_modes.items()}
        for name, j in zip(self.joints, s.joints, strict=True):
            errors = describe_errors(j.error_bits) if j.error_bits else "no error"
            out.append(
                f"  {name:<18} {servo.get(j.system_mode, f'system mode {j.system_mode}'):<9} "
                f"{modes.get(j.control_mode, f'mode {j.control_mode}'):<24} "
                f"q {j.position:+.4f} rad  dq {j.velocity:+.3f} rad/s  effort "
                f"{j.effort:+.2f} N m  {j.temperature:.1f} degC  {errors}"
            )
        return out


def probe(config: HalConfig, packets: int = 5, timeout: float = 0.5) -> list[ControllerProbe]:
    """Send `packets` empty packets to every controller of `config` and check the answers,
    waiting `timeout` s for each. Changes nothing on the controllers."""
    mc = config.backend.master_controller
    assert mc is not None  # a master-controller robot's section (`torobo probe` checks)
    report = []
    for spec, c in zip(link_specs(mc), mc.controllers, strict=True):
        codec = PacketCodec(len(c.joints))
        result = ControllerProbe(spec, list(c.joints), codec.command_size, codec.status_size)
        report.append(result)
        try:
            link = open_link(spec, codec.status_size, lambda data: True, timeout)
        except LinkError as exc:
            result.problem = str(exc)
            continue
        try:
            for k in range(packets):
                stamp = time.monotonic_ns() // 1000 + k
                empty = tuple(JointCommand() for _ in c.joints)
                link.send(codec.encode_command(CommandPacket(stamp, empty)))
                data = link.recv(timeout)
                if data is None:
                    result.problem = f"nothing within {timeout:g} s"
                    continue
                _check(codec, data, result)
        except LinkError as exc:
            result.problem = str(exc)
        finally:
            link.close()
    return report


def _check(codec: PacketCodec, data: bytes, result: ControllerProbe) -> None:
    result.received.append(len(data))
    result.header_ok = tuple(data[:2]) == HEADER
    result.crc_ok = codec.check(data)
    if not result.crc_ok:
        result.crc_match = _which_crc(data)
    try:
        result.status = codec.decode_status(data)
    except PacketError as exc:
        result.problem = str(exc)


def _which_crc(data: bytes) -> str | None:
    """The catalogue CRC-16 and byte order whose value over the packet ends it."""
    body = data[:-2]
    for spec in CATALOGUE:
        crc = Crc16(spec)(body)
        for order, name in (("<", "little-endian"), (">", "big-endian")):
            if struct.pack(order + "H", crc) == data[-2:]:
                return f"{spec.name}, {name}"
    return None
