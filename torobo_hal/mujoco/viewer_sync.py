"""MuJoCo's interactive viewer kept in step with the simulation at a human rate.

Syncing a viewer every physics period would cost the control loop a frame each tick; it is
refreshed at most every `VIEWER_PERIOD` of wall time, and let go of once its window closes.
"""

from __future__ import annotations

import time

import mujoco

from torobo.hal.mujoco.render import open_viewer

VIEWER_PERIOD = 1.0 / 60.0  # s of wall time between viewer refreshes


class ViewerSync:
    """The viewer of one simulation, if open (`handle`; None: no viewer)."""

    def __init__(self) -> None:
        self.handle = None
        self._synced = 0.0  # perf_counter of the last refresh

    def open(self, model: mujoco.MjModel, data: mujoco.MjData, key_callback=None):
        """The viewer, opened now if it is not yet (None where there is no display)."""
        if self.handle is None:
            self.handle = open_viewer(model, data, key_callback)
        return self.handle

    def sync(self) -> None:
        """Refresh the open viewer if `VIEWER_PERIOD` has passed; forget a closed one."""
        if self.handle is None:
            return
        now = time.perf_counter()
        if now - self._synced >= VIEWER_PERIOD:
            if not self.handle.is_running():
                self.handle = None
                return
            self.handle.sync()
            self._synced = now

    def close(self) -> None:
        if self.handle is not None:
            self.handle.close()
            self.handle = None
