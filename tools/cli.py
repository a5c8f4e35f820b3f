"""Entry point of the `torobo` command. Subcommands live in their own modules (listed in
`SUBCOMMANDS`); each adds its parser in `register(subparsers)` and sets `func(args) -> int`."""

from __future__ import annotations

import argparse
import importlib
import sys

from torobo.controllers.errors import ControllerError
from torobo.estimators.errors import EstimatorError
from torobo.hal.errors import HalError
from torobo.hal.gl import prefer_headless_gl
from torobo.pvrnn.errors import PvrnnError
from torobo.tools.interaction.errors import InteractionError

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

# Errors that are the user's to fix (bad config, bad data): printed as one message, exit 2.
USER_ERRORS: tuple[type[Exception], ...] = (
    HalError,
    EstimatorError,
    ControllerError,
    PvrnnError,
    InteractionError,
)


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
    except USER_ERRORS as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
