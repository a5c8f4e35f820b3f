"""`torobo bench NAME [--out FILE]`: run one benchmark and print (and write) its JSON result."""

from __future__ import annotations

import argparse

from torobo.tools.bench.registry import BENCHMARKS, load
from torobo.tools.bench.timing import machine, write_json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench")
    names = p.add_subparsers(dest="benchmark", metavar="NAME", required=True)
    for name in BENCHMARKS:
        mod = load(name)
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
