"""What the virtual master controllers count, per controller."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class DeviceStats:
    """What each controller saw.

    Args:
        packets: command packets taken (and answered).
        resends: packets repeating the last timestamp (answered again, not applied).
        replayed: packets with a timestamp older than the last applied, dropped.
        foreign: packets (UDP) and connections (TCP) from a host other than the one served.
        bad: packets failing the length, header or CRC check, dropped.
        partial_ticks: lockstep: periods run without this controller's packet.
        overruns: realtime: device periods the simulation fell behind the wall clock.
    """

    packets: np.ndarray
    resends: np.ndarray
    replayed: np.ndarray
    foreign: np.ndarray
    bad: np.ndarray
    partial_ticks: np.ndarray
    overruns: int = 0
