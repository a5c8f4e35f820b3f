"""A message's signals compiled to shifts and masks: the fast path of cantools'
`Message.encode(..., scaling=True, strict=True)` and `Message.decode(..., decode_choices=False)`.

The codec runs about forty frames per control tick through this; cantools' general encoder
(range checks through signal lookups, per-call format handling) costs several times more per
frame. The compiled layout does only the bit packing and the same arithmetic as cantools'
conversions (scaling and rounding), so values agree exactly; `tests/hal/test_can_codec.py`
holds the two equal on every message of the description. Messages it cannot compile
(big-endian or floating-point signals, multiplexing) are left to cantools.
"""

from __future__ import annotations

import math

import cantools

from torobo.hal.can.errors import ProtocolError


class BitLayout:
    """Little-endian integer signals of one message at fixed bit positions.

    Args:
        message: the cantools message; use `compile`, which returns None for a message this
            layout cannot represent.
    """

    def __init__(self, message: cantools.database.Message) -> None:
        self.name = message.name
        self.length = message.length
        self._signals = []
        for s in message.signals:
            mask = (1 << s.length) - 1
            tolerance = abs(s.conversion.scale) * 1e-6  # cantools' allowance at the range ends
            lo = -math.inf if s.minimum is None else s.minimum - tolerance
            hi = math.inf if s.maximum is None else s.maximum + tolerance
            choices = frozenset(s.choices) if s.choices else frozenset()
            sign = 1 << (s.length - 1) if s.is_signed else 0
            # cantools' conversions: raw * scale + offset and round((value - offset) / scale),
            # or the raw integer itself for scale 1, offset 0 (its IdentityConversion).
            identity = s.conversion.scale == 1 and s.conversion.offset == 0
            scale, offset = s.conversion.scale, s.conversion.offset
            self._signals.append(
                (s.name, s.start, mask, sign, identity, scale, offset, lo, hi, choices)
            )

    @classmethod
    def compile(cls, message: cantools.database.Message) -> BitLayout | None:
        """The layout of `message`, or None when it needs cantools' general codec."""
        if message.is_multiplexed() or any(
            s.byte_order != "little_endian" or s.is_float for s in message.signals
        ):
            return None
        return cls(message)

    def encode(self, data: dict[str, float]) -> bytes:
        """The payload for `data` (every signal by name, scaled values).

        Raises:
            ProtocolError: a signal missing or outside its range.
        """
        word = 0
        for name, start, mask, _, identity, scale, offset, lo, hi, choices in self._signals:
            try:
                value = data[name]
            except KeyError:
                raise ProtocolError(f"{self.name}: no value for signal {name}") from None
            raw = round(value) if identity else round((value - offset) / scale)
            if not lo <= value <= hi and raw not in choices:
                raise ProtocolError(
                    f"{self.name}: signal {name} = {value} is outside its range "
                    f"[{lo:.10g}, {hi:.10g}]"
                )
            word |= (raw & mask) << start
        return word.to_bytes(self.length, "little")

    def decode(self, payload: bytes) -> dict[str, float]:
        """Every signal of `payload` by name, scaled.

        Raises:
            ProtocolError: the payload is shorter than the message.
        """
        if len(payload) < self.length:
            raise ProtocolError(
                f"{self.name}: {len(payload)} data bytes, the message has {self.length}"
            )
        word = int.from_bytes(payload[: self.length], "little")
        out = {}
        for name, start, mask, sign, identity, scale, offset, *_ in self._signals:
            raw = (word >> start) & mask
            if raw & sign:
                raw -= mask + 1
            out[name] = raw if identity else raw * scale + offset
        return out
