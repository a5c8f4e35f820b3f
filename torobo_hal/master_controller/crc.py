"""CRC-16 in the parametric model (width 16; polynomial, initial value, reflection, final
xor), table-driven. Which algorithm the master controllers use is unverified
(`protocol.UNVERIFIED.crc`); `torobo probe` checks it against a real controller's packets."""

from __future__ import annotations

from torobo.hal.master_controller.protocol import CrcSpec

# Common CRC-16 algorithms with their check values (the CRC catalogue's), for `torobo probe`
# to say which one a controller's packets match when the configured one does not.
CATALOGUE = (
    CrcSpec("CRC-16/CCITT-FALSE", 0x1021, 0xFFFF, False, False, 0x0000, 0x29B1),
    CrcSpec("CRC-16/XMODEM", 0x1021, 0x0000, False, False, 0x0000, 0x31C3),
    CrcSpec("CRC-16/KERMIT", 0x1021, 0x0000, True, True, 0x0000, 0x2189),
    CrcSpec("CRC-16/X-25", 0x1021, 0xFFFF, True, True, 0xFFFF, 0x906E),
    CrcSpec("CRC-16/MODBUS", 0x8005, 0xFFFF, True, True, 0x0000, 0x4B37),
    CrcSpec("CRC-16/ARC", 0x8005, 0x0000, True, True, 0x0000, 0xBB3D),
)


def _reflect(value: int, bits: int) -> int:
    return int(f"{value:0{bits}b}"[::-1], 2)


class Crc16:
    """One CRC-16 algorithm.

    Args:
        spec: its parameters; `spec.check` is verified on construction.

    Raises:
        ValueError: the parameters do not give `spec.check` over b"123456789".
    """

    def __init__(self, spec: CrcSpec) -> None:
        self.spec = spec
        poly = _reflect(spec.poly, 16) if spec.reflect_in else spec.poly
        table = []
        for byte in range(256):
            if spec.reflect_in:
                crc = byte
                for _ in range(8):
                    crc = (crc >> 1) ^ poly if crc & 1 else crc >> 1
            else:
                crc = byte << 8
                for _ in range(8):
                    crc = ((crc << 1) ^ poly if crc & 0x8000 else crc << 1) & 0xFFFF
            table.append(crc)
        self._table = tuple(table)
        self._init = _reflect(spec.init, 16) if spec.reflect_in else spec.init
        if self(b"123456789") != spec.check:
            raise ValueError(
                f"{spec.name}: the parameters give 0x{self(b'123456789'):04X} over "
                f"'123456789', not the check value 0x{spec.check:04X}"
            )

    def __call__(self, data: bytes) -> int:
        """The CRC of `data`."""
        crc, table = self._init, self._table
        if self.spec.reflect_in:
            for b in data:
                crc = (crc >> 8) ^ table[(crc ^ b) & 0xFF]
        else:
            for b in data:
                crc = ((crc << 8) & 0xFFFF) ^ table[((crc >> 8) ^ b) & 0xFF]
        if self.spec.reflect_in != self.spec.reflect_out:
            crc = _reflect(crc, 16)
        return crc ^ self.spec.xor_out
