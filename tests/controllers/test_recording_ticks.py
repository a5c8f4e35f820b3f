"""The ticks table's compact fast path against its reference: the same control-rate and
decimated rows, bit for bit, with hooks that return some of their signals, scalars for
several columns or nothing, and the same refusal of an undeclared signal in a sampled tick and
in one between samples."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from torobo.controllers.errors import RecordingError
from torobo.controllers.recording.levels import Recording
from torobo.controllers.recording.recorder import Recorder, Signal
from torobo.controllers.recording.ticks import TickTable

RATE_HZ = 1000.0
COMPACT = Recording("compact", decimated_hz=100.0, control_rate={"q": ("c", "a"), "h.v": None})


@dataclass
class FakeTick:
    """What the table reads of a tick: its index (the getters below read the rest)."""

    index: int
    q: np.ndarray


SCHEMA = (
    (Signal("tick", "1"), lambda t: t.index),
    (Signal("time", "s"), lambda t: t.index / RATE_HZ),
    (Signal("q", "rad", ("a", "b", "c")), lambda t: t.q),
    (Signal("dq", "rad/s", ("a", "b", "c")), lambda t: -t.q),
)


class Hook:
    """Declares a 3-column and a scalar signal; returns both, one (the 3 columns as one
    scalar), or nothing, by tick; `surprise` at tick `undeclared_at`."""

    signals = (Signal("h.v", "N", ("x", "y", "z")), Signal("h.s", "1"))

    def __init__(self, undeclared_at: int | None = None) -> None:
        self.undeclared_at = undeclared_at

    def __call__(self, tick: FakeTick) -> dict | None:
        k = tick.index
        if k == self.undeclared_at:
            return {"h.s": 1.0, "surprise": 2.0}
        if k % 3 == 0:
            return {"h.v": np.array([k, 2.0 * k, -k]), "h.s": 0.5 * k}
        if k % 3 == 1:
            return {"h.v": 0.25 * k}
        return None


def _record(folder, recording: Recording, fast: bool, hook: Hook, ticks: int) -> None:
    recorder = Recorder(folder, {}, block_rows=16)
    table = TickTable(recorder, SCHEMA, [hook], recording, RATE_HZ, fast=fast)
    rng = np.random.default_rng(3)
    try:
        for k in range(ticks):
            tick = FakeTick(k, rng.normal(size=3))
            table.write(tick, [hook(tick)])
    finally:
        recorder.close()


@pytest.mark.parametrize("recording", [COMPACT, Recording()], ids=["compact", "full"])
def test_fast_ticks_table_records_what_the_reference_does(tmp_path, recording):
    """Every column of every table equal, NaN where a hook left a signal out."""
    for fast in (True, False):
        _record(tmp_path / f"fast{fast}", recording, fast, Hook(), 47)
    names = ("ticks", "decimated") if recording.compact else ("ticks",)
    for name in names:
        a, b = (np.load(tmp_path / f"fast{f}" / f"{name}.npy") for f in (True, False))
        assert a.dtype == b.dtype
        assert a.shape == b.shape == ((5,) if name == "decimated" else (47,))
        for column in a.dtype.names:
            np.testing.assert_array_equal(a[column], b[column], err_msg=f"{name} {column}")
    ticks = np.load(tmp_path / "fastTrue" / "ticks.npy")
    if recording.compact:
        assert ticks.dtype.names == ("time", "q.c", "q.a", "h.v.x", "h.v.y", "h.v.z")
    np.testing.assert_array_equal(ticks["h.v.y"][:3], [0.0, 0.25, np.nan])


@pytest.mark.parametrize("at", [10, 13], ids=["sampled", "between samples"])
@pytest.mark.parametrize("fast", [True, False], ids=["fast", "reference"])
def test_an_undeclared_hook_signal_is_refused(tmp_path, fast, at):
    with pytest.raises(RecordingError, match="returned undeclared signal `surprise`"):
        _record(tmp_path / "run", COMPACT, fast, Hook(undeclared_at=at), 20)
