"""What the command line's options name, read into objects: `--set KEY=VALUE` settings, and
teaching specs in YAML or JSON; the options several commands share, and their default output
folder."""

from __future__ import annotations

import argparse
import datetime
import json
from pathlib import Path

from torobo.configs import DEFAULT_ROBOT
from torobo.controllers.recording.levels import LEVELS
from torobo.files import FileFormatError, parse_yaml
from torobo.hal.errors import ConfigError
from torobo.pvrnn.spec import TeachingSpec, paper_spec


def load_spec(path: str | Path | None) -> TeachingSpec:
    """A teaching spec from a .yaml/.yml or .json file; None: the bundled paper spec."""
    if path is None:
        return paper_spec()
    in_yaml = Path(path).suffix.lower() in (".yaml", ".yml")
    return TeachingSpec.load(path, _strict_yaml if in_yaml else json.loads)


def _strict_yaml(text: str) -> object:
    return parse_yaml(text, "YAML", FileFormatError)


def parse_settings(texts: list[str]) -> dict[str, object]:
    """`--set KEY=VALUE` options as a dict for `torobo.hal.config.override` (values as YAML)."""
    return dict(_setting(t) for t in texts)


def _setting(text: str) -> tuple[str, object]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise ConfigError(f"--set {text}: write KEY=VALUE, e.g. controller.k_p=0.004")
    return key.strip(), parse_yaml(value, f"--set {key.strip()}", ConfigError)


def add_record_argument(p: argparse.ArgumentParser, default: str) -> None:
    """`--record full|compact`, shared by the commands that record runs."""
    p.add_argument(
        "--record",
        choices=LEVELS,
        default=default,
        help="full: every signal of every control tick, float64; compact: every signal at "
        "100 Hz in float32, planner steps in full, and at the control rate only what the "
        "measures need (the planner joints' excess torque, its ground truth, the "
        "experimenter's forces)",
    )


def add_rerun_argument(p: argparse.ArgumentParser, what: str = "the run live") -> None:
    """`--rerun [FILE.rrd]`, shared by the commands that can stream to rerun."""
    p.add_argument(
        "--rerun",
        nargs="?",
        const="spawn",
        default=None,
        metavar="FILE.rrd",
        help=f"stream {what} to the rerun viewer (started on this machine, listening on 127.0.0.1 "
        "only; needs `pip install torobo-hri[view]`), or save it to FILE.rrd",
    )


def add_robot_arguments(p: argparse.ArgumentParser) -> None:
    """`--robot YAML` and `--set KEY=VALUE`, shared by the commands of the interaction."""
    p.add_argument("--robot", default=str(DEFAULT_ROBOT), help="robot YAML")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a robot YAML setting (repeatable, on top of the interaction's), e.g. "
        "controller.k_p=0.004",
    )


def stamped(name: str) -> Path:
    """A new output folder `out/<name>-<date>-<time>` (runs never overwrite each other)."""
    return Path("out") / f"{name}-{datetime.datetime.now():%Y%m%d-%H%M%S}"
