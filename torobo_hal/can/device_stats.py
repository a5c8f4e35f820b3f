"""What the virtual Torobo counts, per bus."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class DeviceStats:
    """What the device saw, per bus.

    Args:
        requests: requests (command sets and SYNCs) answered.
        duplicates: requests whose counter repeated the previous one, ignored.
        stale: requests with an older counter (late), ignored.
        lost: requests skipped over (the counter jumped).
        bad_frames: frames that did not decode.
        partial_ticks: lockstep ticks run without this bus's request.
        overruns: realtime: control periods the device fell behind the wall clock (caught up).
    """

    requests: np.ndarray
    duplicates: np.ndarray
    stale: np.ndarray
    lost: np.ndarray
    bad_frames: np.ndarray
    partial_ticks: np.ndarray
    overruns: int = 0
