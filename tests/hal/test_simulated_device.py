"""The running of a simulated device (torobo_hal/simulated_device.py), with a device whose
simulation is slower than real time: what a loaded machine does to the virtual Torobo."""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace

from torobo.hal.simulated_device import SimulatedDevice

PERIOD = 1e-3  # s
BACKLOG = 20  # periods behind at which the test asks the device to stop


class SlowDevice(SimulatedDevice):
    """A real-time device whose every period takes two periods of wall time to simulate, so
    that each catch-up is longer than the one before. On the first period of a catch-up of at
    least BACKLOG periods it asks (from another thread) to be stopped, and counts the periods
    it simulates after that."""

    def __init__(self) -> None:
        super().__init__("slow-device", realtime=True, period=PERIOD)
        self.stats = SimpleNamespace(overruns=0)
        self._counted = 0  # overruns up to the last catch-up
        self.asked = False
        self.steps_after_stop = 0

    def _open(self) -> None:
        self._reading = SimpleNamespace(time=0.0)

    def _close(self) -> None:
        pass

    def _handle(self, item) -> None:
        pass

    def _step(self) -> None:
        self.steps_after_stop += self.asked
        missed, self._counted = self.stats.overruns - self._counted, self.stats.overruns
        if missed >= BACKLOG and not self.asked:
            self.asked = True
            threading.Thread(target=self.stop).start()
            assert self._stopping.wait(60)  # only bounds a hang
        time.sleep(2 * PERIOD)
        self._reading = SimpleNamespace(time=self._reading.time + PERIOD)


def test_stop_cuts_a_catch_up_short():
    """A real-time device that has fallen behind (a loaded machine) stops when asked, not
    after the periods it still had to catch up (at least 19 here, ever more). Load-proof: the
    stop is asked on the first period of a catch-up, whatever the pace, and the test counts
    periods, not time."""
    device = SlowDevice()
    device.start()
    deadline = time.monotonic() + 60
    while device._thread is not None:  # stopped by the thread the device started
        assert time.monotonic() < deadline, "the device did not stop"
        time.sleep(0.01)
    assert device.asked
    assert device.steps_after_stop == 0
