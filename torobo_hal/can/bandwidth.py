"""How much of a CAN FD bus the protocol needs: worst-case frame lengths and bus load.

The robot YAML's arrangement (`backend.can.buses`) is refused when a bus would be busier than
`max_bus_load` (`arrangement.py`); docs/can.md tabulates the numbers for the Torobo.

Frame length (ISO 11898-1:2015, base format, bit-rate switch on), in bits:

- at the nominal rate: SOF, 11-bit id, RRS, IDE, FDF, res, BRS (17), their worst-case stuff
  bits, and CRC delimiter, ACK slot, ACK delimiter, end of frame, intermission (1+1+1+7+3);
- at the data rate: ESI, DLC (5), the data (8 n), worst-case dynamic stuff bits, the stuff
  count (4), the CRC (17 bits up to 16 data bytes, 21 above) and its fixed stuff bits (one
  before the stuff count and one after every 4 bits).

Worst-case dynamic stuffing is one bit per 4 after the first, floor((bits - 1) / 4), the bound
used for classic CAN's worst-case frame length; real frames are shorter, so the load computed
here is an upper bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from torobo.hal.can.codec import Codec
from torobo.hal.can.errors import ProtocolError

FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
_ARBITRATION = 17  # SOF, id (11), RRS, IDE, FDF, res, BRS
_TRAILER = 13  # CRC delimiter, ACK slot, ACK delimiter, EOF (7), intermission (3)
_STUFF_COUNT = 4  # gray-coded stuff count (3) + parity


def fd_length(payload: int) -> int:
    """The CAN FD data length that carries `payload` bytes (the next valid DLC)."""
    for n in FD_LENGTHS:
        if n >= payload:
            return n
    raise ProtocolError(f"a CAN FD frame carries at most 64 bytes, not {payload}")


def fd_frame_bits(payload: int) -> tuple[int, int]:
    """Worst-case length of a CAN FD base frame with `payload` data bytes, as
    (bits at the nominal rate, bits at the data rate)."""
    n = fd_length(payload)
    data_field = 5 + 8 * n  # ESI, DLC, data
    crc = 17 if n <= 16 else 21
    dynamic_stuff = (_ARBITRATION + data_field - 1) // 4
    nominal_stuff = (_ARBITRATION - 1) // 4
    fixed_stuff = math.ceil((_STUFF_COUNT + crc) / 4)
    nominal = _ARBITRATION + nominal_stuff + _TRAILER
    data = data_field + (dynamic_stuff - nominal_stuff) + _STUFF_COUNT + crc + fixed_stuff
    return nominal, data


def frame_time(payload: int, bitrate: float, data_bitrate: float) -> float:
    """Worst-case time on the wire of one CAN FD frame, in s (bit rates in bit/s)."""
    nominal, data = fd_frame_bits(payload)
    return nominal / bitrate + data / data_bitrate


@dataclass(frozen=True)
class BusLoad:
    """The protocol's traffic on one bus.

    Args:
        frames_per_s: frames per second, both directions.
        tick_s: worst-case wire time of one control tick's frames (one command frame and
            every node's status) in s: the statuses of a tick are all in this long after
            the host sent its command.
        load: worst-case share of the bus's time in use [1].
    """

    frames_per_s: float
    tick_s: float
    load: float


def bus_load(
    n_joints: int,
    rate_hz: float,
    heartbeat_hz: float,
    bitrate: float,
    data_bitrate: float,
    codec: Codec,
) -> BusLoad:
    """Traffic of `n_joints` joint controllers on one bus at the control rate `rate_hz` [Hz]:
    per tick one command frame (the longest request frame) and one STATUS per joint, and each
    node's heartbeat at `heartbeat_hz` [Hz]. NODE_CONTROL frames are sent only on lifecycle
    changes and are left out. Bit rates in bit/s."""
    request = max(codec.payload_bytes(m) for m in ("COMMAND_TORQUE", "COMMAND_POSITION", "SYNC"))
    tick = frame_time(request, bitrate, data_bitrate) + n_joints * frame_time(
        codec.payload_bytes("STATUS"), bitrate, data_bitrate
    )
    heartbeats = n_joints * heartbeat_hz
    busy = rate_hz * tick + heartbeats * frame_time(
        codec.payload_bytes("HEARTBEAT"), bitrate, data_bitrate
    )
    return BusLoad(frames_per_s=rate_hz * (1 + n_joints) + heartbeats, tick_s=tick, load=busy)
