"""The command line's help: every option's default is shown from the parser itself (none typed
by hand), `torobo --version`, and the help that lists the commands imports none of them (nor
torch)."""

from __future__ import annotations

import argparse
import re
import subprocess
import sys

import pytest

from torobo.tools.cli.main import SUBCOMMANDS, build_parser, default_text, main


def _subparsers(parser: argparse.ArgumentParser):
    """(path, parser) of every command and nested command."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, child in action.choices.items():
                yield name, child
                for sub, grandchild in _subparsers(child):
                    yield f"{name} {sub}", grandchild


PARSERS = list(_subparsers(build_parser()))


def _shown(action: argparse.Action) -> bool:
    d = action.default
    return not (d is None or d is False or d is argparse.SUPPRESS or d == [] or d == "")


@pytest.mark.parametrize(("name", "parser"), PARSERS, ids=[n for n, _ in PARSERS])
def test_help_shows_every_default_from_the_parser(name, parser):
    """Each option with a default value has a help string that shows `(default: X)` with X
    the parser's own default, and types no default by hand (an option without a default may
    say in words what happens without it)."""
    text = " ".join(parser.format_help().split())
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction | argparse._SubParsersAction):
            continue
        if _shown(action):
            assert action.help, (name, action.dest, "no help")
            assert "default" not in action.help, (name, action.dest, action.help)
            shown = f"(default: {default_text(action.default)})".replace("%%", "%")
            assert " ".join(shown.split()) in text, (name, action.dest, shown)


def test_demo_help_shows_the_demo_defaults_not_the_experiment_ones():
    """`torobo demo --help` shows the demo's own schedule (420 / 60 / 120 steps)."""
    demo = dict(PARSERS)["demo"]
    text = " ".join(demo.format_help().split())
    for flag, value in (("--steps", 420), ("--first", 60), ("--every", 120)):
        assert demo.get_default(flag[2:]) == value
        assert re.search(rf"{flag} \S+ .*?\(default: {value}\)", text), flag


def test_every_command_is_listed_with_its_summary(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    for name, (_, summary) in SUBCOMMANDS.items():
        assert f"{name} {' '.join(summary.split())}" in out


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert re.fullmatch(r"torobo-hri \d+\.\d+\.\d+\S*\n", capsys.readouterr().out)


@pytest.mark.parametrize("argv", [["--help"], ["run", "--help"]])
def test_help_imports_no_torch(argv):
    """`torobo --help` and `torobo run --help` start without torch (it takes seconds)."""
    code = (
        "import sys\nfrom torobo.tools.cli.main import main\n"
        f"try:\n    main({argv!r})\nexcept SystemExit:\n    pass\n"
        "assert 'torch' not in sys.modules, 'torch imported'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=120)
