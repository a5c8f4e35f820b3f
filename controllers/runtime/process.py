"""What a run changes in the Python process while it runs, and puts back afterwards: Ctrl-C
and SIGTERM ask the loop to stop safely, and in real time the interpreter is tuned for short
ticks."""

from __future__ import annotations

import gc
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

REALTIME_SWITCH_INTERVAL_S = 2e-4
"""Python's GIL switch interval during a real-time run (default 5 ms): a planner thread
running Python code then delays a control tick by at most about this much."""


@contextmanager
def run_settings(realtime: bool, request_stop: Callable[[str], None]) -> Iterator[None]:
    """While the run lasts: the first Ctrl-C (SIGINT) or SIGTERM calls `request_stop` (the
    loop holds, records and stops: the run's status and its last ticks are written), a second
    one raises KeyboardInterrupt (main thread only); in real time the GIL is handed back to the
    control thread sooner, and the objects alive at the start are frozen out of garbage
    collection, so a collection never has to walk them during the run. The caller starts its
    clock inside, after the collection."""
    restore = _catch_stop_signals(request_stop)
    switch = sys.getswitchinterval()
    if realtime:
        sys.setswitchinterval(REALTIME_SWITCH_INTERVAL_S)
        gc.collect()
        gc.freeze()
    try:
        yield
    finally:
        restore()
        sys.setswitchinterval(switch)
        if realtime:
            gc.unfreeze()


STOP_SIGNALS = {signal.SIGINT: "the user (Ctrl-C)", signal.SIGTERM: "SIGTERM"}


def _catch_stop_signals(request_stop: Callable[[str], None]) -> Callable[[], None]:
    """Install the stop handlers; returns the function that restores the previous ones."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    received: list[int] = []

    def handler(signum, frame):
        if received:
            raise KeyboardInterrupt
        received.append(signum)
        request_stop(f"stopped by {STOP_SIGNALS[signal.Signals(signum)]}")

    for s in STOP_SIGNALS:
        signal.signal(s, handler)

    def restore() -> None:
        for s, h in previous.items():
            signal.signal(s, h)

    return restore
