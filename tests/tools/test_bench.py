"""`torobo bench loop | estimator | mujoco_tick | experimenter` on tiny settings: each runs,
writes the JSON it prints, and reports durations that are positive and ordered.
(`bench pvrnn` and `bench can` are exercised in test_cli_pvrnn.py and test_bench_can.py.)
Every benchmark module follows the registry's protocol."""

from __future__ import annotations

import inspect
import json
import os
from pathlib import Path

import pytest

from torobo.tools.bench import registry
from torobo.tools.cli import main

pytestmark = pytest.mark.integration

# The modules of tools/bench/ that measure nothing.
HELPERS = {"__init__", "errors", "registry", "timing"}


def _check_summary(s: dict) -> None:
    assert 0 < s["median_s"] <= s["p99_s"] <= s["max_s"]


@pytest.mark.parametrize(
    "args",
    [
        ["loop", "--ticks", "50", "--seconds", "0.05", "--repeats", "1"],
        ["estimator", "--quick", "--seeds", "1"],
        ["mujoco_tick", "--ticks", "20", "--blocks", "3"],
        ["experimenter", "--ticks", "20", "--blocks", "3"],
    ],
    ids=lambda a: a[0],
)
def test_bench_writes_its_json(args, tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", *args, "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert json.loads(capsys.readouterr().out) == result
    assert result["benchmark"] == args[0]
    assert result["machine"]["cpus"] == os.cpu_count()
    if args[0] == "loop":
        for case in result["overhead"].values():
            _check_summary(case)
        assert result["lockstep"]["realtime_factor"] > 0
    elif args[0] == "estimator":
        for method in ("rnea", "momentum"):
            r = result[method]
            assert 0 <= r["passed"] <= r["cases"] > 0
            assert 0 < r["median_delay_s"] <= r["worst_delay_s"]
    else:
        for case in result["cases"].values():
            _check_summary(case["per_tick"])
            assert case["per_tick"]["n"] == 3


def test_every_benchmark_module_is_registered():
    """Each module of tools/bench/ but its helpers is a benchmark named in the registry."""
    folder = Path(registry.__file__).parent
    modules = {p.stem for p in folder.glob("*.py")} - HELPERS
    assert modules == set(registry.BENCHMARKS)


@pytest.mark.parametrize("name", registry.BENCHMARKS)
def test_every_benchmark_follows_the_protocol(name):
    """Each benchmark's module has `add_arguments(parser)` and `run(args)`, one argument
    each, and a docstring whose first line is its help."""
    module = registry.load(name)
    assert isinstance(module, registry.Benchmark)
    for function in (module.add_arguments, module.run):
        assert len(inspect.signature(function).parameters) == 1, function
    assert (module.__doc__ or "").strip()


def test_a_module_without_the_protocol_is_refused(monkeypatch):
    """The registry refuses a module that lacks `run`, naming the benchmark."""
    monkeypatch.setattr(registry.importlib, "import_module", lambda name: inspect)
    with pytest.raises(TypeError, match="benchmark loop"):
        registry.load("loop")
