"""Sweeps: grids of interaction sessions or training runs (`spec.py`), each a task
(`tasks.py`, `sessions.py`, `training.py`) run in this process or on Ray (`runner.py`,
`cluster.py`), journaled and tabled as they finish (`results.py`); the paper's experiments
(their grids, run as predefined sweeps, their summary and figures: `experiments.py`). The
names below load their module on first use (`torobo.lazy`), so that a task's module used
alone (`training.py`) does not load the sessions' simulation (MuJoCo, Pinocchio, SciPy's
signal processing: 180 MiB)."""

from typing import TYPE_CHECKING

from torobo.lazy import exports

if TYPE_CHECKING:
    from torobo.tools.sweep.errors import SweepError
    from torobo.tools.sweep.experiments import Condition, grid, model_names, run_experiment
    from torobo.tools.sweep.runner import SweepReport, backend, run_sweep
    from torobo.tools.sweep.spec import load_sweep
    from torobo.tools.sweep.tasks import Task

__getattr__ = exports(__name__, __file__)

__all__ = [
    "Condition",
    "SweepError",
    "SweepReport",
    "Task",
    "backend",
    "grid",
    "load_sweep",
    "model_names",
    "run_experiment",
    "run_sweep",
]
