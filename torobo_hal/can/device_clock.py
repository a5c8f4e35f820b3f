"""The device's clock as the host sees it: the STATUS frame's time field wraps around, the
host counts the wraps so that device time keeps increasing."""

from __future__ import annotations

from torobo.hal.can.codec import Codec


class DeviceClock:
    """Device time [s] unwrapped from the frame's wrapping field.

    A reading is first unwrapped (`unwrap`) and only taken (`take`) once the status it came
    with is found plausible, so that a corrupted time never moves the clock.

    Args:
        codec: the protocol codec, for the time field's range and resolution.
    """

    def __init__(self, codec: Codec) -> None:
        self.wrap = codec.signal_range("STATUS", "time")[1] + codec.resolution("STATUS", "time")
        self.now = 0.0  # latest device time taken [s]
        self._raw: float | None = None  # last device time taken, as sent (wrapping)
        self._offset = 0.0  # wraps of the device clock so far [s]

    def unwrap(self, raw: float) -> tuple[float, float]:
        """(device time, wrap offset) of a field value: a value more than half a wrap below
        the last one taken means the clock wrapped."""
        offset = self._offset
        if self._raw is not None and raw < self._raw - self.wrap / 2:
            offset += self.wrap
        return raw + offset, offset

    def take(self, raw: float, offset: float, t: float) -> None:
        """Accept a reading `unwrap(raw)` gave as (t, offset)."""
        self._raw, self._offset = raw, offset
        self.now = max(self.now, t)
