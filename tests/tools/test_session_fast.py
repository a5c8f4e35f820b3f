"""The fast paths against the reference code through a guided interaction session: its first
3.5 s (an attempt guided from 2 s on) record the same ticks, decimated rows and planner steps,
bit for bit, with fast=True and fast=False; only the wall-clock columns differ."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from torobo.configs import DEFAULT_MODEL
from torobo.controllers.recording.recorder import load_run
from torobo.tools.interaction.schedule import Schedule
from torobo.tools.interaction.session import SessionSettings, run_session

pytestmark = pytest.mark.integration

SCHEDULE = Schedule(first=20, every=40, duration=15, steps=35)
WALL_CLOCK = ("tick_s", "io_s", "compute_s")


@pytest.mark.parametrize("record", ["compact", "full"])
def test_fast_session_records_what_the_reference_does(tmp_path, record):
    """Every recorded column but the wall-clock ones is equal; the attempt was guided."""
    settings = SessionSettings(model=str(DEFAULT_MODEL), schedule=SCHEDULE, record=record)
    fast = run_session(settings, tmp_path / "fast")
    reference = run_session(replace(settings, fast=False), tmp_path / "reference")
    assert fast.run.status == reference.run.status == "completed"
    assert [a.as_dict() for a in fast.attempts] == [a.as_dict() for a in reference.attempts]
    assert fast.attempts[0].guide_start is not None
    runs = load_run(fast.folder), load_run(reference.folder)
    names = {name for name, table in runs[0].tables.items() if table is not None}
    assert names == {"ticks", "planner"} | ({"decimated"} if record == "compact" else set())
    for name in names:
        a, b = (run.tables[name] for run in runs)
        assert a.dtype == b.dtype
        assert a.shape == b.shape
        assert a.shape[0] > 0
        for column in a.dtype.names:
            if column.split(".")[0] not in WALL_CLOCK:
                np.testing.assert_array_equal(a[column], b[column], err_msg=f"{name} {column}")
