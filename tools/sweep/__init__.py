"""Sweeps: grids of interaction sessions or training runs (`spec.py`), each a task
(`tasks.py`, `sessions.py`, `training.py`) run in this process or on Ray (`runner.py`,
`cluster.py`), journaled and tabled as they finish (`results.py`); the paper's experiments
(their grids, run as predefined sweeps, their summary and figures: `experiments.py`). The
names below load their module on first use (`torobo.lazy`), so that a task's module used
alone (`training.py`) does not load the sessions' simulation (MuJoCo, Pinocchio, SciPy's
signal processing: 180 MiB)."""

from torobo.lazy import exports

__getattr__ = exports(
    __name__,
    {
        "errors": ("SweepError",),
        "experiments": ("Condition", "grid", "model_names", "run_experiment"),
        "runner": ("SweepReport", "backend", "run_sweep"),
        "spec": ("load_sweep",),
        "tasks": ("Task",),
    },
)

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
