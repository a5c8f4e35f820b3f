"""A virtual controller's parameter table per joint (PID gains, trajectory limits, the
force-following settings, by `UNVERIFIED.parameters` number) and the four general registers
each joint reports: the parameter orders of the protocol, and nothing else."""

from __future__ import annotations

import numpy as np

from torobo.hal.config import HalConfig
from torobo.hal.master_controller.messages import JointOrder
from torobo.hal.master_controller.protocol import PARAMETERS as _P

_NAMED = {  # parameter orders that write one named parameter
    JointOrder.KP: "kp",
    JointOrder.KI: "ki",
    JointOrder.KD: "kd",
    JointOrder.WINDUP_LIMIT: "windup_limit",
    JointOrder.VELOCITY_OVERRIDE: "velocity_override",
    JointOrder.MAX_VELOCITY: "max_velocity",
    JointOrder.MAX_ACCELERATION: "max_acceleration",
    JointOrder.MAX_JERK: "max_jerk",
}
_WRITE = (
    JointOrder.ARBITRARY_PARAMETER,
    JointOrder.PARAMETER_WRITE,
    JointOrder.PARAMETER_WRITE_TEMPORARY,
)
_RESTORE = (JointOrder.PARAMETER_RESTORE, JointOrder.PARAMETER_RESTORE_TEMPORARY)
ORDERS = frozenset(
    (
        *_NAMED,
        *_WRITE,
        *_RESTORE,
        JointOrder.PARAMETER_RESTORE_ALL,
        JointOrder.PARAMETER_READ,
        JointOrder.GENERAL_REGISTER_TYPE,
        JointOrder.SPECIAL_TASK,
    )
)
"""The joint orders this table takes."""


def base_parameters(config: HalConfig) -> dict[int, np.ndarray]:
    """The power-up parameters by number, per joint (config order): the YAML's PID gains,
    the velocity limits, and fixed trajectory limits."""
    pid = [j.pid for j in config.joints.values()]
    n = len(pid)
    return {
        _P["kp"]: np.array([g.kp for g in pid]),
        _P["ki"]: np.array([g.ki for g in pid]),
        _P["kd"]: np.array([g.kd for g in pid]),
        _P["windup_limit"]: np.array([g.i_limit for g in pid]),
        _P["velocity_override"]: np.ones(n),
        _P["max_velocity"]: config.joint_array("velocity_limit"),
        _P["max_acceleration"]: np.full(n, 10.0),
        _P["max_jerk"]: np.full(n, 100.0),
    }


class JointParameters:
    """Each joint's parameters and general registers.

    Args:
        defaults: the power-up parameters by number, per joint (config order).
    """

    def __init__(self, defaults: dict[int, np.ndarray]) -> None:
        self.defaults = defaults
        n = len(next(iter(defaults.values())))
        self._params: list[dict] = [{} for _ in range(n)]
        self._registers = [[0, 0, 0, 0] for _ in range(n)]  # the parameter each one reports
        for j in range(n):
            self.reset(j)

    def reset(self, j: int) -> None:
        """Power-up of joint `j`: the defaults, the registers reporting nothing."""
        self._params[j] = {k: float(v[j]) for k, v in self.defaults.items()}
        self._registers[j] = [0, 0, 0, 0]

    def __getitem__(self, key: tuple[int, str]) -> float:
        """`params[j, name]`: joint `j`'s parameter `name` (`UNVERIFIED.parameters`)."""
        j, name = key
        return self._params[j][_P[name]]

    def settings(self) -> dict[int, np.ndarray]:
        """Every default-known parameter by number, per joint (for the force-following law)."""
        return {k: np.array([p[k] for p in self._params]) for k in self.defaults}

    def apply(self, j: int, order: JointOrder, v: tuple[float, ...]) -> None:
        """Take one parameter order (one of `ORDERS`) for joint `j` with values `v`."""
        p = self._params[j]
        if order in _NAMED:
            p[_P[_NAMED[order]]] = v[0]
        elif order in _WRITE:
            p[round(v[0])] = v[1]
        elif order is JointOrder.PARAMETER_RESTORE_ALL:
            self._params[j] = {k: float(d[j]) for k, d in self.defaults.items()}
        elif order in _RESTORE:
            number = round(v[0])
            if number in self.defaults:
                p[number] = float(self.defaults[number][j])
        elif order is JointOrder.PARAMETER_READ:
            self._registers[j][3] = round(v[0])
        elif order is JointOrder.GENERAL_REGISTER_TYPE:
            if 0 <= round(v[0]) <= 3:
                self._registers[j][round(v[0])] = round(v[1])
        elif order is JointOrder.SPECIAL_TASK:
            p[("task", round(v[0]))] = v[1]

    def register(self, j: int, k: int, quantities: dict[int, float]) -> float:
        """What general register `k` of joint `j` reports: a measured quantity (by parameter
        number, from `quantities`) or a parameter."""
        number = self._registers[j][k]
        if number in quantities:
            return float(quantities[number])
        return float(self._params[j].get(number, 0.0))
