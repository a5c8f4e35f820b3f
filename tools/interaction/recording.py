"""What a session records: `full` or `compact`, where compact keeps at the control rate what
the measures (`metrics.py`) and the figures read there. Apart from the measures so that
`torobo run` records a session's way without loading their signal processing (SciPy's
filters and the classifier: 67 MiB)."""

from __future__ import annotations

from torobo.controllers.recording.levels import Recording

CONTROL_RATE = ("tau_ext", "tau_ext_true")
"""The joint signals the measures read at the control rate, of the planner joints; with the
experimenter's forces (all columns), what a compact recording keeps at that rate."""


def recording(level: str, planner_joints: tuple[str, ...]) -> Recording:
    """The recording of `level` (`full` or `compact`); compact keeps at the control rate what
    `measure` and the figures read there, so that they compute the same from it as from a
    full recording."""
    keep = {**dict.fromkeys(CONTROL_RATE, planner_joints), "experimenter.force": None}
    return Recording(level, control_rate=keep if level == "compact" else {})
