"""One control period of physics: the substeps with the external forces evaluated at every
step, and what the device-side servo and MuJoCo's divergence check saw during them.
"""

from __future__ import annotations

import mujoco
import numpy as np

from torobo.hal.mujoco.data_views import DataViews
from torobo.hal.mujoco.joint_map import JointMap
from torobo.hal.mujoco.perturbation import Perturbations


class PhysicsPeriod:
    """Runs the periods of one simulation.

    Args:
        model, data: the simulation.
        joints: the joints' addresses and the substeps per period.
        views: the data's live views.
        perturbations: applied between `mj_step1` and `mj_step2` of every step.
        servo_limit: per joint [N m], config order: a servo torque at least this is saturated.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        joints: JointMap,
        views: DataViews,
        perturbations: Perturbations,
        servo_limit: np.ndarray,
    ) -> None:
        self._model, self._data = model, data
        self._substeps, self._dadr = joints.substeps, joints.dadr
        self._views = views
        self._perturbations = perturbations
        self._servo_limit = servo_limit

    def run(self, servo: bool) -> tuple[np.ndarray | None, bool]:
        """One period: (per joint, config order, whether the servo hit its torque limit at
        some step, or None when `servo` is off; whether MuJoCo reset the diverged data)."""
        model, data, perturbations = self._model, self._data, self._perturbations
        bad = self._views.bad_acceleration
        resets = bad.number
        saturated = np.zeros(self._dadr.shape[0], dtype=bool) if servo else None
        for _ in range(self._substeps):
            mujoco.mj_step1(model, data)
            perturbations.apply()
            mujoco.mj_step2(model, data)
            if servo:
                saturated |= np.abs(data.qfrc_actuator[self._dadr]) >= self._servo_limit
        return saturated, bad.number != resets
