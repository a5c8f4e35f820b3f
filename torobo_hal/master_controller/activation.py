"""What the host sets on every controller at activation, before servo on, in order: every
joint's PID gains, the force-following settings (device-side compliance), the control mode.
Each is one confirmed command."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from torobo.hal.config import HalConfig
from torobo.hal.master_controller.controller_map import ControllerMap
from torobo.hal.master_controller.messages import ControlMode, JointCommand, JointOrder
from torobo.hal.master_controller.status_check import MODE_CODE

_GAINS = (
    (JointOrder.KP, "kp"),
    (JointOrder.KI, "ki"),
    (JointOrder.KD, "kd"),
    (JointOrder.WINDUP_LIMIT, "i_limit"),
)

Step = tuple[str, Callable[[int], tuple[JointCommand, ...]]]  # (what, entries per controller)


def settings(
    config: HalConfig,
    controllers: ControllerMap,
    mode: ControlMode,
    force_following: dict[int, np.ndarray] | None,
) -> list[Step]:
    """The confirmed commands of activation before servo on: (what, in words; the joint
    entries of controller c). `force_following`: per parameter number, a value per joint
    (config order)."""
    joints = list(config.joints.values())
    steps: list[Step] = []
    for order, gain in _GAINS:
        values = np.array([getattr(j.pid, gain) for j in joints])
        steps.append((order.name.lower(), _entries(controllers, order, values)))
    for number, values in (force_following or {}).items():
        entries = _entries(controllers, JointOrder.ARBITRARY_PARAMETER, values, float(number))
        steps.append((f"force-following parameter {number}", entries))
    code = float(MODE_CODE[mode])
    steps.append(
        (
            f"control mode {mode.value}",
            lambda c: controllers.all(c, JointOrder.CONTROL_MODE, (code,)),
        )
    )
    return steps


def _entries(
    controllers: ControllerMap, order: JointOrder, values: np.ndarray, first: float | None = None
) -> Callable[[int], tuple[JointCommand, ...]]:
    """The joint entries of controller c for one order (bound here, not in a loop's lambda)."""
    return lambda c: controllers.each(c, order, values, first=first)
