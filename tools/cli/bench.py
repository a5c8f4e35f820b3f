"""`torobo bench NAME [--out FILE]`: run one benchmark and print (and write) its JSON result."""

from __future__ import annotations

import argparse
import importlib

from torobo.tools.bench.timing import machine, write_json

BENCHMARKS: dict[str, str] = {
    # name: module in tools/bench/
    "mujoco_tick": "torobo.tools.bench.mujoco_tick",
    "estimator": "torobo.tools.bench.estimator",
    "loop": "torobo.tools.bench.loop",
    "experimenter": "torobo.tools.bench.experimenter",
    "pvrnn": "torobo.tools.bench.pvrnn",
    "pvrnn_scaling": "torobo.tools.bench.pvrnn_scaling",
    "can": "torobo.tools.bench.can",
    "backdrive": "torobo.tools.bench.backdrive",
    "mcc": "torobo.tools.bench.mcc",
    "sweep": "torobo.tools.bench.sweep",
    "session": "torobo.tools.bench.session",
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench")
    names = p.add_subparsers(dest="benchmark", metavar="NAME", required=True)
    for name, module in BENCHMARKS.items():
        mod = importlib.import_module(module)
        q = names.add_parser(name, help=(mod.__doc__ or "").strip().splitlines()[0])
        q.add_argument("--out", default=None, help="write the JSON result to this file too")
        mod.add_arguments(q)
        q.set_defaults(func=_runner(mod, name))


def _runner(mod, name: str):
    def run(args: argparse.Namespace) -> int:
        result = {"benchmark": name, "machine": machine(), **mod.run(args)}
        print(write_json(result, args.out))
        return 0

    return run
