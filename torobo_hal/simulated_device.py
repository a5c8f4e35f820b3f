"""The running of a simulated device (the virtual Torobo on CAN, the virtual master
controllers): a background thread that opens the device, serves what its readers put in the
inbox, steps the simulation in lockstep or paced to the wall clock, and closes; one reader
thread per bus or link. The devices say what a frame or packet means; this is how they run.

A device still running when the interpreter exits is stopped at exit: its thread is a daemon
(a host that forgets `stop()` must not hang its process), and a daemon thread left stepping
MuJoCo while the interpreter finalizes crashed the process (a segmentation fault at exit).
"""

from __future__ import annotations

import atexit
import queue
import threading
import time
from collections.abc import Callable
from typing import Protocol

from torobo.hal.pacing import Pacer

STOP = object()  # inbox marker: leave the loop
READ_POLL = 0.05  # s: how often a reader checks that the device still runs


class _Reading(Protocol):
    """What the running reads of the simulation's last reading."""

    @property
    def time(self) -> float:
        """The simulation's time [s]."""
        ...


class _Stats(Protocol):
    """What the running counts in a device's statistics."""

    overruns: int


class SimulatedDevice:
    """Base of the simulated devices. Subclasses implement `_open` (make the simulation, open
    the buses or links, `_start_readers`), `_close`, `_handle(item)` (one inbox item),
    `_step` (one period of the simulation, updating `_reading`), `_run_lockstep` (serving
    with `_serve_one`), and may override `_due`.

    Args:
        name: the thread's name.
        realtime: pace the simulation to the wall clock (else lockstep).
        period: the simulation's period [s].
    """

    _reading: _Reading  # the simulation's last reading, set by `_open` and `_step`
    stats: _Stats  # the device's counters, made by the subclass

    def __init__(self, name: str, realtime: bool, period: float) -> None:
        self._name = name
        self._realtime = realtime
        self._period = period
        self._inbox: queue.Queue = queue.Queue()
        self._thread: threading.Thread | None = None
        self._readers: list[threading.Thread] = []
        self._ready = threading.Event()
        self._stopping = threading.Event()  # stop() was called: cut a catch-up short
        self._failure: BaseException | None = None
        self._running = False

    def start(self) -> None:
        """Run the device in a background thread of this process; returns once it is open.

        Raises:
            HalError: a bus or link does not open (or whatever else stopped the start).
        """
        if self._thread is not None:
            return
        self._ready.clear()
        self._stopping.clear()
        self._failure = None
        self._thread = threading.Thread(target=self.run, name=self._name, daemon=True)
        self._thread.start()
        _RUNNING.add(self)
        self._ready.wait()
        if self._failure is not None:
            self._thread.join()
            self._thread = None
            _RUNNING.discard(self)
            raise self._failure

    def stop(self) -> None:
        """Close the device and stop the simulation (from another thread). Safe twice."""
        if self._thread is None:
            return
        self._inbox.put(STOP)  # first: a device that returns on the event drains it on close
        self._stopping.set()
        self._thread.join()
        self._thread = None
        _RUNNING.discard(self)

    def run(self) -> None:
        """Serve in this thread until `stop()` (`torobo device` runs this)."""
        try:
            self._open()
        except BaseException as exc:
            self._failure = exc
            self._ready.set()
            self._close()
            return
        self._ready.set()
        try:
            self._run_realtime() if self._realtime else self._run_lockstep()
        finally:
            self._close()

    def _open(self) -> None:
        raise NotImplementedError

    def _close(self) -> None:
        raise NotImplementedError

    def _handle(self, item: object) -> None:
        raise NotImplementedError

    def _step(self) -> None:
        raise NotImplementedError

    def _run_lockstep(self) -> None:
        raise NotImplementedError

    def _start_readers(self, n: int, read: Callable[[int], object | None]) -> None:
        """One thread per bus or link: `read(i)` waits up to READ_POLL for the next item
        (None: nothing) and raises to end the reader; items go to the inbox."""
        self._running = True

        def reader(i: int) -> None:
            while self._running:
                try:
                    item = read(i)
                except Exception:  # the bus or link closed under it
                    return
                if item is not None:
                    self._inbox.put(item)

        self._readers = [
            threading.Thread(target=reader, args=(i,), name=f"{self._name}-{i}", daemon=True)
            for i in range(n)
        ]
        for r in self._readers:
            r.start()

    def _stop_readers(self) -> None:
        self._running = False
        for r in self._readers:
            r.join()
        self._readers = []
        while not self._inbox.empty():  # a later start() begins with an empty inbox
            self._inbox.get_nowait()

    def _serve_one(self, timeout: float) -> bool:
        """Handle the next inbox item, waiting up to `timeout` s. False: stop."""
        try:
            item = self._inbox.get(timeout=timeout)
        except queue.Empty:
            return True
        if item is STOP:
            return False
        self._handle(item)
        return True

    def _due(self, end: float) -> float:
        """Realtime: the wall time [s] to wait for frames until (a device with periodic work,
        such as heartbeats, does it here and returns the time it is next due)."""
        return end

    def _run_realtime(self) -> None:
        alive = [True]

        def serve_until(duration: float) -> None:
            """The Pacer's sleep: serve the inbox until `duration` s passed and it is empty."""
            end = time.perf_counter() + duration
            while alive[0]:
                wait = self._due(end) - time.perf_counter()
                alive[0] = self._serve_one(max(wait, 0.0))
                if time.perf_counter() >= end and self._inbox.empty():
                    return

        pacer = Pacer(True, self._period, sleep=serve_until)
        while alive[0]:
            serve_until(0.0)
            missed = pacer.missed_periods(self._reading.time)
            self.stats.overruns += missed
            for _ in range(missed + 1):  # a device slower than real time falls ever further
                if self._stopping.is_set():  # behind: stop() must not wait for the catch-up
                    return
                self._step()
            pacer.wait_until(self._reading.time)


_RUNNING: set[SimulatedDevice] = set()  # started in a background thread and not yet stopped


def running_devices() -> list[SimulatedDevice]:
    """The devices started in a background thread of this process and not yet stopped."""
    return list(_RUNNING)


@atexit.register
def _stop_running() -> None:
    """At interpreter exit (after the non-daemon threads ended), stop every device left
    running, before finalization tears down what their threads use."""
    for device in running_devices():
        device.stop()
