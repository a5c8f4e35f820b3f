"""Recording of a simulation's ground truth beside the estimate (simulation side only)."""

from __future__ import annotations

from torobo.controllers.recording.recorder import Signal
from torobo.controllers.recording.ticks import Tick


class ExternalTorqueTruth:
    """Tick hook recording the external joint torque that really acted on a simulated robot
    (`tau_ext_true`, N m, config order) in the same row as its estimate `tau_ext`.

    The robot must offer `external_torque` (the MuJoCo backend does): the torque that acted
    during the physics step that ended at the tick's reading, which is the step the
    estimate of that reading sees.

    Args:
        robot: the simulated robot.
    """

    def __init__(self, robot) -> None:
        self.robot = robot
        self.signals = (Signal("tau_ext_true", "N m", tuple(robot.joint_names)),)

    def __call__(self, tick: Tick) -> dict:
        return {"tau_ext_true": self.robot.external_torque}

    @staticmethod
    def available(robot) -> bool:
        """Whether `robot` reports its ground-truth external torque."""
        return hasattr(type(robot), "external_torque")
