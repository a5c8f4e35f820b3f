"""Rotations as MuJoCo computes them: rotation vectors and matrices of the hands' paths (the
compiled grip has their twins in `grip_kernel`)."""

from __future__ import annotations

import mujoco
import numpy as np


def rotation_vector(r: np.ndarray) -> np.ndarray:
    """The rotation vector [rad] (axis times angle, angle in [0, pi]) of a rotation matrix."""
    quaternion = np.zeros(4)
    mujoco.mju_mat2Quat(quaternion, np.ascontiguousarray(r, dtype=float).reshape(9))
    out = np.zeros(3)
    mujoco.mju_quat2Vel(out, quaternion, 1.0)
    return out


def rotation_matrix(v: np.ndarray) -> np.ndarray:
    """The rotation matrix of a rotation vector [rad]."""
    quaternion, out = np.zeros(4), np.zeros(9)
    angle = float(np.linalg.norm(v))
    mujoco.mju_axisAngle2Quat(quaternion, v / angle if angle > 0 else np.array([1.0, 0, 0]), angle)
    mujoco.mju_quat2Mat(out, quaternion)
    return out.reshape(3, 3)
