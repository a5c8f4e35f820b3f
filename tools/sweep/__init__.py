"""Sweeps: grids of interaction sessions or training runs (`spec.py`), each a task
(`tasks.py`, `sessions.py`, `training.py`) run in this process or on Ray (`runner.py`,
`cluster.py`), journaled and tabled as they finish (`results.py`); the paper's experiments
as predefined sweeps (`experiments.py`). The names below load their module on first use
(`torobo.lazy`), so that `torobo train`, which uses `training.py` alone, does not load the
sessions' simulation (MuJoCo, Pinocchio, SciPy's signal processing: 180 MiB)."""

from typing import TYPE_CHECKING

from torobo.lazy import exports

if TYPE_CHECKING:
    from torobo.tools.sweep.errors import SweepError
    from torobo.tools.sweep.runner import SweepReport, backend, run_sweep
    from torobo.tools.sweep.spec import load_sweep
    from torobo.tools.sweep.tasks import Task

__getattr__ = exports(__name__, __file__)

__all__ = ["SweepError", "SweepReport", "Task", "backend", "load_sweep", "run_sweep"]
