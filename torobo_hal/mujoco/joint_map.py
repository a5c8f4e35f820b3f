"""Where each configured joint lives in a MuJoCo model: its qpos and dof addresses, its motor,
and how many physics steps make one control period.

The model's joints and actuators are found by name, whatever their order in the MJCF, and
checked once at connect, so the control path indexes plain arrays (config order).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from torobo.hal.config import HalConfig
from torobo.hal.errors import ConfigError


@dataclass(frozen=True)
class JointMap:
    """The configured joints' addresses in one model, config order.

    Args:
        qadr: index of each joint's position in `qpos`.
        dadr: index of each joint's dof in `qvel`, `qfrc_*`.
        act: the actuator id of each joint's motor.
        substeps: physics steps per control period.
    """

    qadr: np.ndarray
    dadr: np.ndarray
    act: np.ndarray
    substeps: int

    @classmethod
    def of(cls, model: mujoco.MjModel, config: HalConfig, period: float) -> JointMap:
        """The map of `config`'s joints in `model`, control period `period` [s]; raises
        ConfigError for a joint without a direct motor or a period that is not a whole
        number of timesteps."""
        path, where = config.model_path, config.path or "robot config"
        joints, actuators = [], []
        for name in config.joint_names:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            act = [a for a in range(model.nu) if jid >= 0 and model.actuator_trnid[a, 0] == jid]
            if not act:
                raise ConfigError(
                    f"{where}: joints.{name}: no actuated joint of that name in {path}"
                )
            a = act[0]
            if model.actuator_dyntype[a] != mujoco.mjtDyn.mjDYN_NONE or not np.array_equal(
                model.actuator_gear[a], [1, 0, 0, 0, 0, 0]
            ):
                raise ConfigError(
                    f"{where}: joints.{name}: its actuator in {path.name} must be a direct joint "
                    "motor (gear 1, no activation dynamics) so that commands are joint torques"
                )
            joints.append(jid)
            actuators.append(a)
        joints = np.array(joints)
        substeps = round(period / model.opt.timestep)
        if abs(substeps * model.opt.timestep - period) > 1e-9 or substeps < 1:
            raise ConfigError(
                f"{where}: control.rate_hz: the period {period} s is not a whole number of "
                f"model timesteps ({model.opt.timestep} s)"
            )
        return cls(
            qadr=model.jnt_qposadr[joints].astype(np.intp),
            dadr=model.jnt_dofadr[joints].astype(np.intp),
            act=np.array(actuators),
            substeps=substeps,
        )


def load_model(config: HalConfig, period: float) -> tuple[mujoco.MjModel, JointMap]:
    """`config`'s MJCF loaded and its joints mapped; a model that does not load, or does not
    fit the config, is a ConfigError."""
    path = config.model_path
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise ConfigError(f"{path}: the model does not load: {exc}") from None
    return model, JointMap.of(model, config, period)


def at_home(model: mujoco.MjModel, joints: JointMap, home: np.ndarray) -> mujoco.MjData:
    """New data of `model` at rest in the posture `home` [rad] (config order), its derived
    quantities computed (after the actuators are set up: `mj_forward` evaluates them)."""
    data = mujoco.MjData(model)
    data.qpos[joints.qadr] = home
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    return data
