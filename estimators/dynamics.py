"""Rigid-body dynamics of the robot from its MJCF, with Pinocchio, in config joint order.

The same MJCF drives MuJoCo; Pinocchio reads its joint armature, so with zero joint damping
and friction (our model) the two agree on inverse dynamics (tests/configs/test_configs.py). Every
method takes and returns arrays in the joint order given at construction, SI units.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from torobo.estimators.errors import ModelError


class RigidBodyDynamics:
    """Inverse dynamics, mass matrix, Coriolis matrix and gravity of a fixed-base robot.

    Args:
        model_path: the robot's MJCF file.
        joint_names: the joints in the caller's order (config order). They must be exactly the
            model's joints in the model's order: the arrays are then passed to Pinocchio as
            they are, without reindexing on every call.

    Raises:
        ModelError: the file does not load, or its joints differ from `joint_names`.
    """

    def __init__(self, model_path: str | Path, joint_names: Sequence[str]) -> None:
        path = Path(model_path)
        if not path.is_file():
            raise ModelError(f"robot model {path} does not exist")
        try:
            model = pin.buildModelFromMJCF(str(path))
        except (RuntimeError, ValueError) as exc:
            raise ModelError(f"Pinocchio cannot load {path}: {exc}") from None
        names = tuple(model.names)[1:]  # names[0] is the universe
        if names != tuple(joint_names):
            raise ModelError(
                f"the joints of {path.name} ({', '.join(names)}) are not the config's joints in "
                f"config order ({', '.join(joint_names)}); list the config's `joints` in the "
                "model's order"
            )
        if model.nq != model.nv or model.nv != len(names):
            raise ModelError(
                f"{path.name}: every joint must be a 1-DoF hinge or slide "
                f"(nq={model.nq}, nv={model.nv}, joints={len(names)})"
            )
        self.model = model
        self.data = model.createData()
        self.joint_names = names
        self.n = model.nv

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Joint torque [N m] that produces acceleration `ddq` [rad/s^2] at position `q` [rad]
        and velocity `dq` [rad/s] with no external force: M(q) ddq + C(q, dq) dq + g(q)."""
        return pin.rnea(self.model, self.data, q, dq, ddq).copy()

    def residual(
        self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, tau: np.ndarray
    ) -> np.ndarray:
        """`inverse_dynamics(q, dq, ddq) - tau` [N m] as a new array, without the copy
        between them."""
        return pin.rnea(self.model, self.data, q, dq, ddq) - tau

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Torque [N m] that holds the robot still against gravity at `q` [rad]: g(q)."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia M(q) [kg m^2], armature included, full symmetric (n, n)."""
        M = pin.crba(self.model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T

    def coriolis_matrix(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Coriolis matrix C(q, dq) [kg m^2/s] with dM/dt = C + C^T, shape (n, n)."""
        return pin.computeCoriolisMatrix(self.model, self.data, q, dq).copy()
