"""Signals of a run folder by name, from whichever table holds them: the control-rate `ticks`
table, else a compact recording's `decimated` one (`torobo.controllers.recording.levels`)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from torobo.controllers.recording.recorder import Run


def series(
    run: Run, name: str, labels: Sequence[str] | None = None
) -> tuple[np.ndarray, np.ndarray] | None:
    """(time [s], values) of a tick signal, its columns `labels` (None: all), or None when
    the run records it in no tick table."""
    for table in ("ticks", "decimated"):
        if not run.has(name, table) or run.tables.get(table) is None:
            continue
        columns = run.meta["tables"][table]["signals"][name]["columns"]
        if labels is None or all(f"{name}.{x}" in columns for x in labels):
            return run.signal("time", table), run.signal(name, table, labels)
    return None


def planner_layers(run: Run, prefix: str) -> list[str]:
    """The planner signals `<prefix><l>` of every layer l (e.g. `kl_layer`), bottom first."""
    if not run.has("time", "planner"):
        return []
    names = run.meta["tables"]["planner"]["signals"]
    found = [n for n in names if n.startswith(prefix) and n[len(prefix) :].isdigit()]
    return sorted(found, key=lambda n: int(n[len(prefix) :]))
