"""The host's timestamps, which every status echoes. Lockstep: a tick's stamp is the device
time it runs until, so the stamps are the simulated clock; realtime: the host's clock."""

from __future__ import annotations

import time

from torobo.hal.master_controller.protocol import UNVERIFIED


class HostStamps:
    """Hands out increasing host timestamps (counts of `UNVERIFIED.timestamp_s`).

    Args:
        lockstep: the controllers' pacing is lockstep (else realtime).
        rate_hz: the control rate [1/s]: a lockstep tick advances one period.
    """

    def __init__(self, lockstep: bool, rate_hz: float) -> None:
        self._lockstep = lockstep
        self._period_us = round(1.0 / rate_hz / UNVERIFIED.timestamp_s)
        self.last = 0  # last host timestamp handed out
        self._tick_us: int | None = None  # lockstep: device time the next tick runs until

    def next(self, tick: bool = False) -> int:
        """The next host timestamp. Lockstep: a tick's stamp is the device time it runs
        until; other packets stay inside the current device period. Realtime: host clock."""
        if self._lockstep:
            base = self._tick_us if self._tick_us is not None else 0
            if tick:
                self._tick_us = base + self._period_us
                stamp = self._tick_us
            else:
                stamp = max(self.last + 1, base + 1)
        else:
            stamp = max(self.last + 1, time.monotonic_ns() // 1000)
        self.last = stamp
        return stamp

    def meet(self, device_clock: int) -> None:
        """Lockstep: the first confirmed statuses tell the device's time [counts]; the ticks
        count on from there."""
        if self._lockstep and self._tick_us is None:
            self._tick_us = device_clock
