"""`torobo experiment 1|2`: the paper's kinaesthetic-interaction experiments in simulation.

Experiment 1: each model x w^i in {0.01, 0.05, 0.1}: a session of 2200 planner steps in which
the simulated experimenter attempts a trained transition every 200 steps from step 200.
Experiment 2: w^i = 0.01, each model x trained / untrained transitions. Writes per-attempt
`attempts.csv` (and .parquet), `summary.json` (means, standard deviations, tests with
p-values), the figures and every session's recording into OUT. Lockstep: the results depend on
the seed only. The sessions run as a sweep (`torobo sweep`): on a local Ray by default, one by
one with --serial, the same attempts either way; a rerun with the same --out resumes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from torobo.configs import DEFAULT_ROBOT, PAPER_MODELS
from torobo.tools.cli.inputs import parse_settings
from torobo.tools.cli.sweep import add_where_arguments, where
from torobo.tools.interaction.experiments import grid, model_names, stamped
from torobo.tools.interaction.schedule import Schedule
from torobo.tools.interaction.session import EXPERIMENTERS, SessionSettings
from torobo.tools.interaction.statistics import summary_text
from torobo.tools.sweep.experiments import run_experiment


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "experiment",
        help="run Experiment 1 or 2 of the paper in simulation",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_session_arguments(p)
    p.add_argument("number", type=int, choices=[1, 2], help="which experiment")
    p.add_argument(
        "--models",
        nargs="+",
        default=[str(p) for p in PAPER_MODELS.values()],
        help="PV-RNN checkpoints (default: the three bundled paper models)",
    )
    p.add_argument(
        "--w",
        type=float,
        nargs="+",
        default=None,
        help="meta-priors w^i (default: 0.01 0.05 0.1 for experiment 1, 0.01 for 2)",
    )
    p.add_argument(
        "--out", default=None, help="output folder (default out/experiment<N>-<date>-<time>)"
    )
    add_where_arguments(p)
    p.set_defaults(func=run)


def add_session_arguments(p: argparse.ArgumentParser) -> None:
    """The options of a session, shared by `experiment` and `demo`."""
    d = SessionSettings(model="")
    p.add_argument("--seed", type=int, default=0, help="seed of the first session (default 0)")
    schedule = (
        ("--steps", d.schedule.steps, "planner steps per session"),
        ("--first", d.schedule.first, "step of the first attempt"),
        ("--every", d.schedule.every, "steps between attempts"),
        ("--duration", d.schedule.duration, "longest attempt and averaging period"),
    )
    for flag, default, what in schedule:
        p.add_argument(flag, type=int, default=default, help=f"{what} (default {default})")
    p.add_argument("--window", type=int, default=d.window, help="error-regression window")
    p.add_argument(
        "--iterations", type=int, default=d.iterations, help="error-regression iterations per step"
    )
    p.add_argument(
        "--proposal",
        type=_proposal,
        default=d.proposal,
        help="error regression's proposal factor r in (0, 1), or `none` for plain error "
        f"regression (default {d.proposal:g})",
    )
    p.add_argument(
        "--experimenter",
        choices=EXPERIMENTERS,
        default=d.experimenter,
        help="`person`: the grip firms up while the robot lags and loosens when it shakes; "
        f"`constant`: a fixed impedance (default {d.experimenter})",
    )
    experimenter = (
        ("--stiffness", d.stiffness, "experimenter hand stiffness [N/m]"),
        ("--damping", d.damping, "experimenter hand damping [N s/m]"),
        ("--force-limit", d.force_limit, "experimenter force limit per hand [N]"),
        ("--release-force", d.release_force, "let go below this mean hand force [N]"),
    )
    for flag, default, what in experimenter:
        p.add_argument(flag, type=float, default=default, help=f"{what} (default {default:g})")
    p.add_argument("--robot", default=str(DEFAULT_ROBOT), help="robot YAML (default: bundled)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a robot YAML setting (repeatable), e.g. controller.k_p=0.004",
    )


def _proposal(text: str) -> float | None:
    if text.lower() == "none":
        return None
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text}: a factor in (0, 1), or none") from None


def session_settings(args: argparse.Namespace, model: str) -> SessionSettings:
    return SessionSettings(
        model=model,
        seed=args.seed,
        schedule=Schedule(args.first, args.every, args.duration, args.steps),
        window=args.window,
        iterations=args.iterations,
        proposal=args.proposal,
        experimenter=args.experimenter,
        stiffness=args.stiffness,
        damping=args.damping,
        force_limit=args.force_limit,
        release_force=args.release_force,
        robot=args.robot,
        overrides=parse_settings(args.set),
    )


def run(args: argparse.Namespace) -> int:
    models = model_names(args.models)
    out = Path(args.out) if args.out else stamped(f"experiment{args.number}")
    conditions = grid(args.number, models, tuple(args.w) if args.w else None)
    print(
        f"experiment {args.number}: {len(conditions)} sessions of {args.steps} planner steps "
        f"-> {out}"
    )
    base = session_settings(args, args.models[0])
    summary, report = run_experiment(args.number, conditions, base, out, **where(args))
    print(summary_text(summary))
    for f in report.failed:
        print(f"failed: {f['name']}: {f['error']}")
    print(
        f"attempts: {out / 'attempts.csv'}; summary: {out / 'summary.json'}; figures: "
        f"{out / f'experiment{args.number}.png'}, {out / 'time_development.png'}"
    )
    return 1 if report.failed else 0
