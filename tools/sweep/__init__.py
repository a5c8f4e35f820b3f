"""Sweeps: grids of interaction sessions or training runs (`spec.py`), each a task
(`tasks.py`, `sessions.py`, `training.py`) run in this process or on Ray (`runner.py`,
`cluster.py`), journaled and tabled as they finish (`results.py`); the paper's experiments
as predefined sweeps (`experiments.py`)."""

from torobo.tools.sweep.errors import SweepError
from torobo.tools.sweep.runner import SweepReport, backend, run_sweep
from torobo.tools.sweep.spec import load_sweep
from torobo.tools.sweep.tasks import Task

__all__ = ["SweepError", "SweepReport", "Task", "backend", "load_sweep", "run_sweep"]
