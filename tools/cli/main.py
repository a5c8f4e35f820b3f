"""Entry point of the `torobo` command. Subcommands live in their own modules (listed in
`SUBCOMMANDS` with their one-line help); each adds its parser in `register(subparsers)` and
sets `func(args) -> int`. Only the module of the command given is imported, so that
`torobo --help` and `torobo run --help` start without loading torch, MuJoCo or numba."""

from __future__ import annotations

import argparse
import importlib
import sys
from importlib import metadata
from pathlib import Path

from torobo.errors import ToroboError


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


SUBCOMMANDS: dict[str, tuple[str, str]] = {
    # name: (module, one-line help shown by `torobo --help`)
    "check": ("torobo.tools.cli.check", "validate a robot YAML and print a summary"),
    "run": ("torobo.tools.cli.run", "run the control loop with a planner and record it"),
    "view": ("torobo.tools.cli.view", "plot a run folder, or send it to the rerun viewer"),
    "interact": (
        "torobo.tools.cli.interact",
        "guide the simulated Torobo yourself with the mouse, the PV-RNN driving it",
    ),
    "bench": ("torobo.tools.cli.bench", "run a benchmark, write JSON"),
    "dataset": (
        "torobo.tools.cli.dataset",
        "generate PFSM teaching data (default: the paper's), print the spec, check a file",
    ),
    "train": ("torobo.tools.cli.train", "train a PV-RNN on teaching data (BPTT, Adam)"),
    "generate": ("torobo.tools.cli.generate", "prior generation from a trained PV-RNN"),
    "analyze": (
        "torobo.tools.cli.analyze",
        "classify cycles and estimate PFSM transition probabilities (JSON)",
    ),
    "regress": ("torobo.tools.cli.regress", "online error regression along a recorded sequence"),
    "device": (
        "torobo.tools.cli.device",
        "run the virtual Torobo of a robot YAML: CAN joint controllers or master controllers "
        "(docs/can.md, docs/master-controller.md)",
    ),
    "probe": (
        "torobo.tools.cli.probe",
        "read the master controllers without moving anything (docs/hardware.md)",
    ),
    "export": ("torobo.tools.cli.export", "copy a trained model without its training state"),
    "experiment": (
        "torobo.tools.cli.experiment",
        "run Experiment 1 or 2 of the paper in simulation",
    ),
    "sweep": (
        "torobo.tools.cli.sweep",
        "run a grid of sessions or trainings, on Ray or one by one (docs/sweep.md)",
    ),
    "demo": (
        "torobo.tools.cli.demo",
        "a short simulated interaction on the bundled defaults (the main job)",
    ),
    "teach": ("torobo.tools.cli.teach", "record teaching data by moving the compliant robot"),
    "warm-up": (
        "torobo.tools.cli.warm_up",
        "compile the kernels now, which the first run of a fresh install does otherwise",
    ),
}


class HelpFormatter(argparse.HelpFormatter):
    """Every option's default, shown from the parser itself (no help string types one): as
    `(default: X)` after the help, for options whose default is a value (not None, not a
    flag's False). Descriptions with line breaks are kept as written."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            default is None
            or default is False
            or default is argparse.SUPPRESS
            or (isinstance(default, list | str) and not default)
            or isinstance(action, argparse._HelpAction | argparse._VersionAction)
        ):
            return text
        return f"{text} (default: {default_text(action.default)})".strip()

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if "\n" in text.strip():
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


def default_text(value: object) -> str:
    """A default as the user would type it: lists space-separated, bundled files by their
    place in the package (`bundled robots/torobo.yaml`)."""
    if isinstance(value, list | tuple):
        return " ".join(default_text(v) for v in value)
    if isinstance(value, str | Path):
        from torobo.configs import ROBOTS_DIR

        path = Path(value)
        if path.is_absolute() and path.is_relative_to(ROBOTS_DIR.parent):
            return f"bundled {path.relative_to(ROBOTS_DIR.parent)}"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value).replace("%", "%%")  # argparse %-formats help strings


def version() -> str:
    return f"torobo-hri {metadata.version('torobo-hri')}"


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The command line's parser, with the full parser of `command` (None: of every
    subcommand; a name not in SUBCOMMANDS: of none, listing them)."""
    parser = argparse.ArgumentParser(
        prog="torobo",
        description="torobo-hri: PV-RNN driven physical human-robot interaction on Torobo.",
        formatter_class=HelpFormatter,
    )
    parser.add_argument("--version", action="version", version=version())
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    add_parser = sub.add_parser

    def listed(name: str, **kwargs) -> argparse.ArgumentParser:
        """`add_parser` with the command's one-line help from SUBCOMMANDS."""
        summary = SUBCOMMANDS[name][1]
        kwargs.setdefault("description", summary)
        return add_parser(name, help=summary, **kwargs)

    sub.add_parser = listed  # type: ignore[method-assign]  # each subcommand's parser gets its help line
    for name, (module, _) in SUBCOMMANDS.items():
        if command is None or name == command:
            importlib.import_module(module).register(sub)
        else:  # listed only; its module is not imported
            listed(name, add_help=False)
    _format_all(parser)
    return parser


def _format_all(parser: argparse.ArgumentParser) -> None:
    """Our formatter on the parser and every subparser below it (argparse does not pass a
    formatter down)."""
    parser.formatter_class = HelpFormatter
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                _format_all(child)


def command_of(argv: list[str]) -> str | None:
    """The subcommand named in `argv`: its first word that is not an option."""
    return next((a for a in argv if not a.startswith("-")), None)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = command_of(argv)
    if command in SUBCOMMANDS:
        from torobo.hal.gl import prefer_headless_gl

        prefer_headless_gl()  # before the subcommand imports MuJoCo
    args = build_parser(command if command in SUBCOMMANDS else "").parse_args(argv)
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
