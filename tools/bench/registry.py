"""The benchmarks of `torobo bench`, by name, and the protocol each one's module follows.

A benchmark is a module of this package named for it, with `add_arguments(parser)` (its
options) and `run(args) -> dict` (its result, which the command writes as JSON beside the
machine's description); its docstring's first line is its help. A new benchmark is its
module and one entry in `BENCHMARKS`."""

from __future__ import annotations

import argparse
import importlib
from typing import Protocol, runtime_checkable

BENCHMARKS: tuple[str, ...] = (
    "mujoco_tick",
    "estimator",
    "loop",
    "experimenter",
    "pvrnn",
    "pvrnn_scaling",
    "can",
    "backdrive",
    "mcc",
    "sweep",
    "session",
)
"""Every benchmark's name (its module in this package), in the order `torobo bench` lists
them."""


@runtime_checkable
class Benchmark(Protocol):
    """What `torobo bench NAME` calls of a benchmark's module."""

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Add the benchmark's options to its subcommand's parser."""

    def run(self, args: argparse.Namespace) -> dict:
        """Measure as the options say; the result, JSON-serializable."""


def load(name: str) -> Benchmark:
    """The module of benchmark `name` (one of `BENCHMARKS`), checked against `Benchmark`.

    Raises:
        TypeError: the module lacks a function of the protocol.
    """
    module = importlib.import_module(f"{__package__}.{name}")
    if not isinstance(module, Benchmark):
        raise TypeError(f"benchmark {name}: its module needs add_arguments(parser) and run(args)")
    return module
