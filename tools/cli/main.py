"""Entry point of the `torobo` command. Subcommands live in their own modules (listed in
`SUBCOMMANDS`); each adds its parser in `register(subparsers)` and sets `func(args) -> int`."""

from __future__ import annotations

import argparse
import importlib
import sys

from torobo.errors import ToroboError
from torobo.hal.gl import prefer_headless_gl

prefer_headless_gl()  # before any subcommand imports MuJoCo

class UsageError(ToroboError, ValueError):
    """An option value no command can use (a negative seed, a step count below one)."""


COUNTS = {"seed": 0, "steps": 1}
"""Options every command reads the same way, with their least value: a seed is a whole
number >= 0 (numpy refuses negative seeds), a number of steps at least 1 (slicing would read
-5 as all but the last five)."""


def check_counts(args: argparse.Namespace) -> None:
    """Refuse a `--seed` or `--steps` below its least value, whichever command it is for.

    Raises:
        UsageError: naming the option, the value and the least value.
    """
    for name, least in COUNTS.items():
        value = getattr(args, name, None)
        if value is not None and value < least:
            raise UsageError(f"--{name} {value}: give a whole number >= {least}")


SUBCOMMANDS = [
    "torobo.tools.cli.check",
    "torobo.tools.cli.run",
    "torobo.tools.cli.bench",
    "torobo.tools.cli.dataset",
    "torobo.tools.cli.train",
    "torobo.tools.cli.generate",
    "torobo.tools.cli.analyze",
    "torobo.tools.cli.regress",
    "torobo.tools.cli.device",
    "torobo.tools.cli.probe",
    "torobo.tools.cli.export",
    "torobo.tools.cli.experiment",
    "torobo.tools.cli.sweep",
    "torobo.tools.cli.demo",
    "torobo.tools.cli.teach",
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
        check_counts(args)
        return int(args.func(args) or 0)
    except ToroboError as exc:  # the user's to fix (bad config, bad data): one line, exit 2
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a file or folder named on the command line cannot be used
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
