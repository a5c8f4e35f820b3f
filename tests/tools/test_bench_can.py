"""`torobo bench can` runs and writes its JSON (a few ticks; the numbers are the benchmark's)."""

from __future__ import annotations

import json

import pytest

from torobo.tools.cli import main

pytestmark = pytest.mark.integration


def test_bench_can_writes_json(tmp_path, capsys):
    """Every case runs, the two-process one over udp_loopback, and reports tick times, round
    trips and host CPU per tick. Load-proof: the real-time cases run on the wall clock with the
    bench's short status and watchdog timeouts (what it measures), so a starved machine may
    fault them; the bench then says so in one line and writes nothing, which is the one other
    outcome this test accepts."""
    out = tmp_path / "can.json"
    code = main(["bench", "can", "--ticks", "50", "--out", str(out)])
    captured = capsys.readouterr()
    if code != 0:
        assert code == 2
        lines = captured.err.splitlines()
        assert len(lines) == 1, captured.err
        assert lines[0].startswith("error: the benchmark faulted: "), lines[0]
        assert len(lines[0]) > len("error: the benchmark faulted: ") + 10  # the reason in words
        assert not out.exists()
        return
    result = json.loads(out.read_text())
    assert result["benchmark"] == "can"
    assert set(result["cases"]) == {"mujoco", "can_lockstep", "can_realtime", "can_loopback"}
    assert result["cases"]["can_loopback"]["round_trip"]["n"] == 50
    assert result["cases"]["can_lockstep"]["round_trip"]["n"] == 50
    assert result["cases"]["can_lockstep"]["max_rate_hz"] > 0
    # at most one status per joint and tick can be lost (the run did not fault)
    statuses = result["ticks_per_case"] * result["joints"]
    assert 0 <= result["cases"]["can_realtime"]["lost_statuses"] <= statuses
    assert result["can_lockstep_tick_vs_mujoco"] > 1
    assert json.loads(captured.out) == result
