"""Recording of a run: the recorder (run folders that numpy and pandas open in one line), the
tick and its table's schema, the planner table's schema, and the simulation's ground truth."""

from torobo.controllers.recording.ground_truth import ExternalTorqueTruth
from torobo.controllers.recording.planner_steps import AppliedStep, PlannerTable, planner_schema
from torobo.controllers.recording.recorder import Recorder, Run, Signal, Table, load_run
from torobo.controllers.recording.ticks import PHASES, Tick, TickHook, TickTable, tick_schema

__all__ = [
    "PHASES",
    "AppliedStep",
    "ExternalTorqueTruth",
    "PlannerTable",
    "Recorder",
    "Run",
    "Signal",
    "Table",
    "Tick",
    "TickHook",
    "TickTable",
    "load_run",
    "planner_schema",
    "tick_schema",
]
