"""Both hands' state of the last physics step, shared by the experimenter and its grip.

Written by whichever grip runs (the compiled one rebinds the arrays to views of its kernel's
record, the reference one writes them from Python), read by the experimenter's ground-truth
properties: so those read the same way in both modes. Rows: `HANDS` order.
"""

from __future__ import annotations

import math

import numpy as np

from torobo.hal.mujoco.guidance import Guidance, Mode


class HandState:
    """The last physics step of both hands and of the guidance (rows: `HANDS` order)."""

    def __init__(self) -> None:
        self.force = np.zeros((2, 3))  # on the robot hand [N], world frame
        self.torque = np.zeros((2, 3))  # [N m]
        self.hand = np.zeros((2, 3))  # hand site position x_h [m]
        self.hand_velocity = np.zeros((2, 3))  # v_h [m/s]
        self.saturated = np.zeros(2, dtype=bool)  # F_max clipped the force
        self.target = np.zeros((2, 3))  # path position p [m]
        self.target_velocity = np.zeros((2, 3))  # v_p [m/s]
        self.target_frame: np.ndarray | None = None  # path orientation, None: force only
        self.target_spin = np.zeros((2, 3))  # its angular velocity [rad/s]
        self.grip = 0.0
        self.mode = Mode.FOLLOW
        self.step_time = math.nan  # sim time of the physics step the values belong to

    def begin(self, guidance: Guidance, t: float) -> None:
        """Mode and grip weight of the physics step at sim time `t` (both grips)."""
        self.step_time = t
        self.mode = guidance.update(t)
        self.grip = guidance.grip_at(t)

    def let_go(self) -> None:
        """No force from now on (the experimenter detached)."""
        self.force[:] = 0.0
        self.torque[:] = 0.0
        self.saturated[:] = False
        self.grip, self.mode = 0.0, Mode.FOLLOW
        self.step_time = math.nan

    def anchors(self) -> np.ndarray:
        """(2, 3) anchor positions x_a = x_h + w (p - x_h) [m], a new array."""
        if self.grip == 0.0:
            return self.hand.copy()
        return self.hand + self.grip * (self.target - self.hand)

    def anchor_velocities(self) -> np.ndarray:
        """(2, 3) anchor velocities v_a = v_h + w (v_p - v_h) [m/s], a new array."""
        if self.grip == 0.0:
            return self.hand_velocity.copy()
        return self.hand_velocity + self.grip * (self.target_velocity - self.hand_velocity)
