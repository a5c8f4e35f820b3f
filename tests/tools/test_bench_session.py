"""`torobo bench session`: the part clock's own times on a fake clock, the goals' verdicts,
the refusals, one instrumented and one plain session of a few steps in process, and (slow)
the whole command on tiny settings."""

from __future__ import annotations

import json
import multiprocessing
import os

import pytest

from torobo.configs import DEFAULT_MODEL
from torobo.tools.bench import session as bench
from torobo.tools.bench.timing import single_thread
from torobo.tools.cli import main


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_a_part_gets_its_own_time_without_the_parts_it_calls():
    now = FakeClock()
    clock = bench.PartClock(now)

    def inner():
        now.t += 2.0

    timed_inner = clock.wrap(inner, "experimenter")

    def outer():
        now.t += 1.0
        timed_inner()
        now.t += 3.0

    clock.wrap(outer, "physics")()
    assert clock.total["physics"] == 4.0
    assert clock.total["experimenter"] == 2.0


def test_an_unknown_part_is_refused():
    with pytest.raises(bench.BenchmarkError, match="unknown part 'physic': one of physics"):
        bench.PartClock().wrap(print, "physic")


def test_goals_say_met_or_by_what_factor_missed():
    fast = {"realtime_factor": 12.0, "planner_step_median_s": 5e-3, "control_tick_median_s": 50e-6}
    goals = bench._goals(fast, ratio=4.0)
    assert goals["realtime_factor"] == {"goal": 10.0, "measured": 12.0, "met": True}
    assert goals["realtime_factor_stretch"]["missed_by_factor"] == pytest.approx(20 / 12)
    assert goals["speedup_over_reference"]["missed_by_factor"] == pytest.approx(2.0)
    assert goals["planner_step_median_s"]["missed_by_factor"] == pytest.approx(2.0)
    assert goals["control_tick_median_s"]["met"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--steps", "1"], "--steps 1: must be at least 2"),
        (["--parts-steps", "0"], "--parts-steps 0: must be at least 2"),
        (["--repeat", "0"], "--repeat 0: must be at least 1"),
        (["--pin", "4096"], "--pin 4096: this process may run on CPUs"),
    ],
)
def test_bad_settings_are_refused_in_one_line(args, message, capsys):
    assert main(["bench", "session", *args]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert "Traceback" not in err


@pytest.mark.integration
def test_a_plain_and_an_instrumented_session_of_a_few_steps():
    """In process: the plain run's figures are positive and consistent; the instrumented
    run's parts are positive where the session has them and add up to its ticks."""
    plain = bench._plain_run(str(DEFAULT_MODEL), 4, True)
    assert plain["ticks"] == 400
    assert plain["robot_time_s"] == pytest.approx(0.4)
    assert plain["realtime_factor"] == pytest.approx(0.4 / plain["wall_s"])
    assert 0 < plain["control_tick_median_s"] <= plain["control_tick_p99_s"]
    assert 0 < plain["planner_step_median_s"] <= plain["planner_step_p99_s"]
    parts = bench._parts_run(str(DEFAULT_MODEL), 4, False)
    for part in bench.PARTS:
        assert parts[f"{part}_us"] > 0, part
    total = sum(parts[f"{p}_us"] for p in (*bench.PARTS, "other"))
    assert total == pytest.approx(1e6 * parts["mean_tick_s"])


@pytest.mark.slow
def test_the_command_writes_both_implementations_and_the_goals(tmp_path, capsys):
    out = tmp_path / "s.json"
    args = ["--steps", "4", "--parts-steps", "4", "--repeat", "1", "--pin", "0"]
    assert main(["bench", "session", *args, "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert json.loads(capsys.readouterr().out) == result
    assert result["machine"]["cpus"] == os.cpu_count()
    for name in ("fast", "reference"):
        assert result[name]["ticks"] == 400
        assert result[name]["parts"]["steps"] == 4
    assert set(result["goals"]) == {
        "realtime_factor",
        "realtime_factor_stretch",
        "speedup_over_reference",
        "planner_step_median_s",
        "control_tick_median_s",
    }


def _threads() -> dict:
    """The measuring process's thread budgets: every loaded thread pool's and numba's."""
    import numba
    from threadpoolctl import threadpool_info

    return {
        "pools": [p["num_threads"] for p in threadpool_info()],
        "numba": numba.get_num_threads(),
    }


def test_a_measuring_process_runs_one_thread_everywhere():
    """The bench's process is set to one thread after numpy has loaded (its OpenBLAS read
    OMP_NUM_THREADS at load, so the variable alone would leave its threads)."""
    context = multiprocessing.get_context("spawn")
    with context.Pool(1, initializer=single_thread, initargs=(None,)) as pool:
        threads = pool.apply(_threads)
    assert threads["numba"] == 1
    assert threads["pools"]
    assert set(threads["pools"]) == {1}
