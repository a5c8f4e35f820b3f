"""The MjData arrays the control path touches, as views fixed for the data's life.

An attribute of MjData makes a new view each time it is read; taking them once keeps that
cost off every tick.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass(frozen=True)
class DataViews:
    """Live views of one MjData (MuJoCo order, not config order)."""

    qpos: np.ndarray
    qvel: np.ndarray
    qfrc_actuator: np.ndarray
    ctrl: np.ndarray
    bad_acceleration: mujoco.MjWarningStat  # its `number` counts MuJoCo's divergence resets

    @classmethod
    def of(cls, data: mujoco.MjData) -> DataViews:
        return cls(
            qpos=data.qpos,
            qvel=data.qvel,
            qfrc_actuator=data.qfrc_actuator,
            ctrl=data.ctrl,
            bad_acceleration=data.warning[mujoco.mjtWarning.mjWARN_BADQACC],
        )
