"""The joint motors as MuJoCo actuators: a torque motor, or the joint controller's own servo.

One actuator per configured joint, reconfigured in place (gain and bias parameters of the
MjModel), so every mode runs inside MuJoCo at the physics rate:

- torque:   tau = u                                    (u: commanded torque [N m])
- servo:    tau = kp (u - q) - kd dq                   (u: position target [rad])

and in both, tau is clipped to [-torque_limit, torque_limit] by the actuator's force range.
The servo is the stand-in for a real joint controller's position loop (device side); its
damping term is integrated implicitly by MuJoCo's implicitfast integrator, so high gains stay
stable at 1 ms. Commands are clipped by the backend before they get here.
"""

from __future__ import annotations

import mujoco
import numpy as np

from torobo.hal.config import HalConfig


class JointActuators:
    """Mode switching of the joint motors.

    Args:
        model: the MuJoCo model; its actuator parameters are changed in place.
        actuators: actuator id of every joint, config order.
        torque_limit: largest torque of each joint [N m], config order.
        kp: servo stiffness of each joint [N m/rad], config order.
        kd: servo damping of each joint [N m s/rad], config order.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        actuators: np.ndarray,
        torque_limit: np.ndarray,
        kp: np.ndarray,
        kd: np.ndarray,
    ) -> None:
        self._model = model
        self._ids = actuators
        self._kp = kp
        self._kd = kd
        model.actuator_ctrllimited[actuators] = 0  # commands are clipped (and counted) upstream
        model.actuator_forcelimited[actuators] = 1
        model.actuator_forcerange[actuators, 0] = -torque_limit
        model.actuator_forcerange[actuators, 1] = torque_limit
        model.actuator_gaintype[actuators] = mujoco.mjtGain.mjGAIN_FIXED
        self.servo = False
        self.torque_mode()

    @classmethod
    def for_config(cls, model: mujoco.MjModel, actuators: np.ndarray, config: HalConfig):
        """The motors of `config`'s joints (`actuators`, config order) with its torque limits
        and servo gains."""
        pid = [j.pid for j in config.joints.values()]
        return cls(
            model,
            actuators,
            config.joint_array("torque_limit"),
            kp=np.array([g.kp for g in pid]),
            kd=np.array([g.kd for g in pid]),
        )

    def torque_mode(self) -> None:
        """ctrl is the joint torque [N m]."""
        m, a = self._model, self._ids
        m.actuator_gainprm[a, :] = 0.0
        m.actuator_gainprm[a, 0] = 1.0
        m.actuator_biastype[a] = mujoco.mjtBias.mjBIAS_NONE
        m.actuator_biasprm[a, :] = 0.0
        self.servo = False

    def servo_mode(self) -> None:
        """ctrl is the joint position target [rad] of the PD servo."""
        m, a = self._model, self._ids
        m.actuator_gainprm[a, :] = 0.0
        m.actuator_gainprm[a, 0] = self._kp
        m.actuator_biastype[a] = mujoco.mjtBias.mjBIAS_AFFINE
        m.actuator_biasprm[a, :] = 0.0
        m.actuator_biasprm[a, 1] = -self._kp
        m.actuator_biasprm[a, 2] = -self._kd
        self.servo = True
