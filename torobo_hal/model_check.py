"""The robot YAML checked against its MJCF, the one source of the robot's kinematics: the
joints it configures exist and are actuated, its limits lie inside the model's, and the
control period is a whole number of model timesteps."""

from __future__ import annotations

from torobo.hal.config import HalConfig
from torobo.hal.errors import ConfigError


def check_against_model(config: HalConfig) -> None:
    """Check that the config and its MJCF agree: the model loads, every actuated joint is
    configured, limits lie inside the model's, and the timestep divides the control period.

    Raises:
        ConfigError: naming the file, the key path and the disagreement.
    """
    import mujoco  # deferred: validation of the YAML alone needs no simulator

    where = config.path or "robot config"
    model_path = config.model_path
    if not model_path.is_file():
        raise ConfigError(f"{where}: model: model file {model_path} does not exist")
    try:
        model = mujoco.MjModel.from_xml_path(str(model_path))
    except ValueError as exc:
        raise ConfigError(f"{where}: model: {model_path} does not load: {exc}") from None

    joint_ids = {}
    for name in config.joints:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise ConfigError(f"{where}: joints.{name}: no joint of that name in {model_path.name}")
        joint_ids[name] = jid
    actuated = {
        mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(model.actuator_trnid[a, 0]))
        for a in range(model.nu)
    }
    unconfigured = sorted(actuated - set(config.joints))
    if unconfigured:
        raise ConfigError(
            f"{where}: joints: the model actuates {', '.join(unconfigured)}, which the config "
            "does not list (every actuated joint must be configured)"
        )
    for name, joint in config.joints.items():
        jid = joint_ids[name]
        lo, hi = model.jnt_range[jid]
        plo, phi = joint.position_limits
        if model.jnt_limited[jid] and (plo < lo - 1e-9 or phi > hi + 1e-9):
            raise ConfigError(
                f"{where}: joints.{name}.position_limits: [{plo}, {phi}] rad is outside the "
                f"model's range [{lo:.6g}, {hi:.6g}] rad"
            )
        act = [a for a in range(model.nu) if model.actuator_trnid[a, 0] == jid]
        if not act:
            raise ConfigError(f"{where}: joints.{name}: the model has no actuator on this joint")
        a = act[0]
        if model.actuator_forcelimited[a]:
            flo, fhi = model.actuator_forcerange[a]
            if joint.torque_limit > min(-flo, fhi) + 1e-9:
                raise ConfigError(
                    f"{where}: joints.{name}.torque_limit: {joint.torque_limit} N m exceeds the "
                    f"model actuator's force range [{flo:.6g}, {fhi:.6g}] N m"
                )
    period = 1.0 / config.control.rate_hz
    steps = period / model.opt.timestep
    if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
        raise ConfigError(
            f"{where}: control.rate_hz: the control period {period} s is not a whole number of "
            f"model timesteps ({model.opt.timestep} s)"
        )
