"""What is wrong in a controller's fresh status: error bits, a joint not in the servo state
or control mode the host set, or a value the shared plausibility check refuses."""

from __future__ import annotations

from torobo.hal.master_controller.controller_map import ControllerMap
from torobo.hal.master_controller.messages import ControlMode, StatusPacket
from torobo.hal.master_controller.protocol import UNVERIFIED
from torobo.hal.plausibility import PlausibilityCheck

SERVO_ON = UNVERIFIED.system_modes["servo_on"]
MODE_CODE = {ControlMode(k): v for k, v in UNVERIFIED.control_modes.items()}

Problem = tuple[str | None, str]  # (joint or None, what happened in plain words)


class StatusCheck:
    """Judges statuses joint by joint, in plain words naming the controller and the joint.

    Args:
        controllers: the controllers and their joints.
        joint_names: every joint's name, config order.
        plausibility: the shared check of each value against its bounds and the last one.
    """

    def __init__(
        self,
        controllers: ControllerMap,
        joint_names: tuple[str, ...],
        plausibility: PlausibilityCheck,
    ) -> None:
        self._map = controllers
        self._names = joint_names
        self._plausibility = plausibility

    def faults(self, c: int, s: StatusPacket, mode: ControlMode | None) -> list[Problem]:
        """Errors reported in a status of controller `c`; with `mode` (the robot is active),
        also every joint not servo-on in that control mode."""
        problems: list[Problem] = []
        name = self._map.names[c]
        want = MODE_CODE[mode] if mode is not None else None
        for k, js in enumerate(s.joints):
            joint = self._names[self._map.slots[c][k]]
            if js.error_bits:
                problems.append(
                    (
                        joint,
                        f"the controller {name} reports {joint}: {describe_errors(js.error_bits)}",
                    )
                )
            elif mode is not None and js.system_mode != SERVO_ON:
                problems.append(
                    (
                        joint,
                        f"the controller {name} reports {joint} servo-off while the robot "
                        "is active (it restarted, or was switched off by someone else)",
                    )
                )
            elif mode is not None and js.control_mode != want:
                problems.append(
                    (
                        joint,
                        f"the controller {name} reports {joint} in control mode "
                        f"{js.control_mode}, not {mode.value} ({want}) as set",
                    )
                )
        return problems

    def implausible(self, c: int, s: StatusPacket, requests: int) -> list[Problem]:
        """The first joint of a fresh status of controller `c` that the plausibility check
        refuses, with why (a status is taken whole or not at all). `requests`: packets sent
        so far (the host's clock in lockstep)."""
        t = s.timestamp * UNVERIFIED.timestamp_s
        for k, js in enumerate(s.joints):
            j = int(self._map.slots[c][k])
            why = self._plausibility.check(j, js.position, js.velocity, js.effort, t, requests)
            if why:
                joint = self._names[j]
                return [
                    (
                        joint,
                        f"the status of {joint} from the controller {self._map.names[c]} {why}",
                    )
                ]
        return []


def describe_errors(bits: int) -> str:
    """The error bits of a joint in words (`UNVERIFIED.error_bits`)."""
    known = UNVERIFIED.error_bits
    words = [
        f"{known[b][1]} (error bit {b}, {known[b][0]})" if b in known else f"error bit {b}"
        for b in range(32)
        if bits >> b & 1
    ]
    return "; ".join(words)
