"""The control stack above the HAL, by kind: the control law of a tick (`law/`: excess-torque
filter, gain fusion, safety limiter, PID), the planners (`planners/`: protocol, hold, replay,
the registry), the recording (`recording/`: run folders, the tick and its schema) and the
fixed-rate loop that runs them (`runtime/`). The layers here know no robot YAML:
`torobo.build.build_loop(config, robot, planner)` wires a loop from one. See docs/control.md
and docs/architecture.md.
"""

from torobo.controllers.errors import (
    ControllerError,
    ControlSettingError,
    NonFiniteTargetError,
    PlannerError,
    RecordingError,
)
from torobo.controllers.recording import Recorder, Signal, Tick, TickHook, load_run
from torobo.controllers.runtime import ControlLoop, LoopStats, RunResult
from torobo.import_root import require_name

require_name(__name__, "torobo.controllers")

__all__ = [
    "ControlLoop",
    "ControlSettingError",
    "ControllerError",
    "LoopStats",
    "NonFiniteTargetError",
    "PlannerError",
    "Recorder",
    "RecordingError",
    "RunResult",
    "Signal",
    "Tick",
    "TickHook",
    "load_run",
]
