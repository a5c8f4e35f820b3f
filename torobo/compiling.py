"""The kernels' warm-up, stated: numba compiles a kernel at its first call with new argument
types (on a fresh install 80-220 s for the PV-RNN's on the loaded 2-core machine) and loads
it from its cache (beside the sources, in __pycache__) ever after (0.6 s for the PV-RNN's,
0.2 s for all the others). So that this wait is never a silent control tick, each part that
owns kernels compiles them where it is built, before the loop starts and before a robot is
activated, inside `announced`: a compilation is a line on stderr with its time, a load from
the cache says nothing.

Below every layer (numba is imported only when a block runs), so that the PV-RNN and the
HAL use it without importing each other."""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager

_ACTIVE: list[str] = []  # the group being announced: an inner block counts toward it


@contextmanager
def announced(group: str) -> Iterator[None]:
    """Run the block; when numba compiles in it (not when it only loads from the cache), say
    `compiling GROUP ...` on stderr as the compilation starts and its time when the block
    ends. A block inside another counts toward the outer one's line."""
    if _ACTIVE:
        yield
        return
    from numba.core import event

    t0 = time.perf_counter()
    told: list[bool] = []

    class Tell(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            if not told:
                told.append(True)
                print(f"compiling {group} ...", end=" ", file=sys.stderr, flush=True)

        def on_end(self, ev: event.Event) -> None:
            pass

    _ACTIVE.append(group)
    try:
        with event.install_listener("numba:compile", Tell()):
            yield
    finally:
        _ACTIVE.pop()
        if told:
            seconds = time.perf_counter() - t0
            shown = f"{seconds:.0f}" if seconds >= 10 else f"{seconds:.1f}"
            print(f"{shown} s (once; cached after)", file=sys.stderr, flush=True)


def compile_for(kernel, *args) -> None:
    """Compile `kernel` (a numba dispatcher) for the types of `args`, or load it from the
    cache, without running it: what its first call with such arguments would do, without
    touching the arrays."""
    import numba

    kernel.compile(tuple(numba.typeof(a) for a in args))
