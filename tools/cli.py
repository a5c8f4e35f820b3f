"""Entry point of the `torobo` command. Subcommands live in their own modules (listed in
`SUBCOMMANDS`); each adds its parser in `register(subparsers)` and sets `func(args) -> int`."""

from __future__ import annotations

import argparse
import importlib
import sys

from torobo.errors import ToroboError
from torobo.hal.gl import prefer_headless_gl

prefer_headless_gl()  # before any subcommand imports MuJoCo

SUBCOMMANDS = [
    "torobo.tools.check",
    "torobo.tools.run",
    "torobo.tools.bench_cmd",
    "torobo.tools.dataset",
    "torobo.tools.train",
    "torobo.tools.generate",
    "torobo.tools.analyze",
    "torobo.tools.regress",
    "torobo.tools.device",
    "torobo.tools.export",
    "torobo.tools.experiment",
    "torobo.tools.demo",
    "torobo.tools.teach",
]



def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="torobo",
        description="torobo-hri: PV-RNN driven physical human-robot interaction on Torobo.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in SUBCOMMANDS:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ToroboError as exc:  # the user's to fix (bad config, bad data): one line, exit 2
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
