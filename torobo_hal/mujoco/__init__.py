"""The MuJoCo backend: the robot simulated behind the HAL interface, with the simulation-only
extras (perturbations and their ground truth, offscreen frames, the simulated experimenter) for
tests and experiments.

`MujocoRobot` (`backend.py`, the robot interface) is built from parts, one concern each:
`joint_map.py` (the model loaded and its joints mapped), `actuators.py`, `command_bounds.py`,
`data_views.py`, `physics_period.py` (one control period of physics), `sensors.py`; its
simulation-only surface is `SimulationApi` (`simulation_api.py`), with `perturbation.py`,
`viewer_sync.py` and `render.py` (docs/hal.md). The `Experimenter` (`experimenter.py`) is
built from `guidance.py` (follow, guide, release), `hand_state.py` (the hands' last step,
shared by its two grips), `grip_kernel.py` (the compiled grip), `reference_grip.py` (the
Python one) and `rotations.py` (docs/experimenter.md).
"""

from torobo.hal.mujoco.backend import MujocoRobot, SimStats
from torobo.hal.mujoco.effort import Cocontraction, Effort
from torobo.hal.mujoco.experimenter import (
    CartesianPath,
    Experimenter,
    HandImpedance,
    HandKinematics,
    Mode,
)
from torobo.hal.mujoco.perturbation import AppliedWrench, Perturbation, Wrench, WrenchHook
from torobo.hal.mujoco.render import Marker

__all__ = [
    "AppliedWrench",
    "CartesianPath",
    "Cocontraction",
    "Effort",
    "Experimenter",
    "HandImpedance",
    "HandKinematics",
    "Marker",
    "Mode",
    "MujocoRobot",
    "Perturbation",
    "SimStats",
    "Wrench",
    "WrenchHook",
]
