"""What a run changes in the Python process while it runs, and puts back afterwards: Ctrl-C
asks the loop to stop, and in real time the interpreter is tuned for short ticks."""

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
    """While the run lasts: the first Ctrl-C calls `request_stop`, a second one raises
    KeyboardInterrupt (main thread only); in real time the GIL is handed back to the control
    thread sooner, and the objects alive at the start are frozen out of garbage collection,
    so a collection never has to walk them during the run."""
    restore = _catch_sigint(request_stop)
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


def _catch_sigint(request_stop: Callable[[str], None]) -> Callable[[], None]:
    """Install the Ctrl-C handler; returns the function that restores the previous one."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = signal.getsignal(signal.SIGINT)
    pressed = []

    def handler(signum, frame):
        if pressed:
            raise KeyboardInterrupt
        pressed.append(True)
        request_stop("stopped by the user (Ctrl-C)")

    signal.signal(signal.SIGINT, handler)
    return lambda: signal.signal(signal.SIGINT, previous)
