"""`torobo bench can` runs and writes its JSON (a few ticks; the numbers are the benchmark's)."""

from __future__ import annotations

import json

from torobo.tools.cli import main


def test_bench_can_writes_json(tmp_path, capsys):
    """Every case runs, the two-process one over udp_loopback, and reports tick times, round
    trips and host CPU per tick."""
    out = tmp_path / "can.json"
    assert main(["bench", "can", "--ticks", "50", "--out", str(out)]) == 0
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
    assert json.loads(capsys.readouterr().out) == result
