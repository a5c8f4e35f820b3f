"""The progress bars: in a terminal, a loop's robot time with its real-time factor and the
time left, and an experiment's bars over its sessions; nothing outside a terminal."""

from __future__ import annotations

import io
from types import SimpleNamespace

from rich.console import Console

from torobo.tools.cli import progress


def _stats(t: float, overruns: int = 0) -> SimpleNamespace:
    return SimpleNamespace(
        sim_time_s=t,
        realtime_factor=2.5,
        tick_s={"median_s": 120e-6},
        overruns=overruns,
        planner_misses=0,
    )


def _terminal(monkeypatch) -> io.StringIO:
    out = io.StringIO()
    console = Console(file=out, force_terminal=True, width=160, color_system=None)
    monkeypatch.setattr(progress, "STDERR", console)
    return out


def test_loop_bar_shows_robot_time_speed_and_time_left(monkeypatch):
    out = _terminal(monkeypatch)
    with progress.bars() as p:
        bar = progress.LoopBar(p, "run", 10.0)
        bar(_stats(4.0, overruns=3))
        assert p.tasks[bar.task].completed == 4.0
        p.refresh()
    text = out.getvalue()
    assert "run" in text
    assert "4/10" in text
    assert "2.5x real time, tick  120 us, 3 overruns" in text
    assert "ETA" in text


def test_no_bars_outside_a_terminal(monkeypatch):
    out = io.StringIO()
    monkeypatch.setattr(progress, "STDERR", Console(file=out, force_terminal=False))
    with progress.bars() as p:
        progress.LoopBar(p, "run", 10.0)(_stats(5.0))
    assert out.getvalue() == ""
