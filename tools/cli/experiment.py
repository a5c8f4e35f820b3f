"""`torobo experiment 1|2`: the paper's kinaesthetic-interaction experiments in simulation.

Experiment 1: each model x w^i in {0.01, 0.05, 0.1}: a session of 2200 planner steps (0.1 s
each) in which the simulated experimenter attempts a trained transition every 200 steps from
step 200.
Experiment 2: w^i = 0.01, each model x trained / untrained transitions.
`--seeds K`: K sessions of each (model i, replicate r: seed + r x models + i), for 95 %
intervals over sessions. Writes per-attempt `attempts.csv` (and .parquet), `summary.json`
(means, standard deviations, tests with p-values, success rates with Wilson intervals, means
and ratios with session-bootstrap intervals, Cliff's delta, with --seeds 2 or more tests over
sessions per model and with the model as a block), the figures and every session's
recording into OUT (`--record compact` by default: about an eighth of the full size, the same
measures and figures). Lockstep: the results depend on the seed only. The sessions run as a
sweep (`torobo sweep`): on a local Ray by default (replicates in parallel), one by one with
--serial, the same attempts either way; a rerun with the same --out resumes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from torobo.configs import PAPER_MODELS
from torobo.tools.cli.inputs import (
    add_record_argument,
    add_robot_arguments,
    parse_settings,
    stamped,
)
from torobo.tools.cli.sweep import add_where_arguments, where
from torobo.tools.interaction.schedule import Schedule
from torobo.tools.interaction.session import EXPERIMENTERS, SessionSettings, warm_up
from torobo.tools.interaction.statistics import summary_text
from torobo.tools.sweep.experiments import grid, model_names, run_experiment


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "experiment",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_session_arguments(p)
    p.add_argument("number", type=int, choices=[1, 2], help="which experiment")
    p.add_argument(
        "--models",
        nargs="+",
        default=[str(p) for p in PAPER_MODELS.values()],
        help="PV-RNN checkpoints (the three bundled paper models)",
    )
    p.add_argument(
        "--w",
        type=float,
        nargs="+",
        default=None,
        help="meta-priors w^i; default: 0.01 0.05 0.1 for experiment 1, 0.01 for 2",
    )
    p.add_argument(
        "--seeds",
        type=int,
        default=1,
        help="sessions per model and condition, on consecutive seeds (replicates for the "
        "intervals over sessions)",
    )
    p.add_argument(
        "--out", default=None, help="output folder; default: out/experiment<N>-<date>-<time>"
    )
    add_where_arguments(p)
    p.set_defaults(func=run)


def add_session_arguments(p: argparse.ArgumentParser) -> None:
    """The options of a session, shared by `experiment` and `demo`."""
    d = SessionSettings(model="")
    p.add_argument("--seed", type=int, default=0, help="seed of the first session")
    schedule = (
        ("--steps", d.schedule.steps, "session length [planner steps of 0.1 s]"),
        ("--first", d.schedule.first, "first attempt's start [planner step]"),
        ("--every", d.schedule.every, "time between attempts [planner steps]"),
        ("--duration", d.schedule.duration, "longest attempt and averaging period [planner steps]"),
    )
    for flag, default, what in schedule:
        p.add_argument(flag, type=int, default=default, help=what)
    p.add_argument(
        "--window", type=int, default=d.window, help="error-regression window [planner steps]"
    )
    p.add_argument(
        "--iterations",
        type=int,
        default=d.iterations,
        help="error-regression Adam updates per planner step",
    )
    p.add_argument(
        "--proposal",
        type=_proposal,
        default=d.proposal,
        help="error regression's proposal factor r in (0, 1), or `none` for plain error regression",
    )
    p.add_argument(
        "--experimenter",
        choices=EXPERIMENTERS,
        default=d.experimenter,
        help="`person`: the grip firms up while the robot lags and loosens when it shakes; "
        "`constant`: a fixed impedance",
    )
    experimenter = (
        ("--stiffness", d.stiffness, "experimenter hand stiffness [N/m]"),
        ("--damping", d.damping, "experimenter hand damping [N s/m]"),
        ("--force-limit", d.force_limit, "experimenter force limit per hand [N]"),
        ("--release-force", d.release_force, "let go below this mean hand force [N]"),
    )
    for flag, value, what in experimenter:
        p.add_argument(flag, type=float, default=value, help=what)
    p.add_argument(
        "--release-cycles",
        type=_at_least_one,
        default=d.release_cycles,
        help="let go after this many guided cycles in a row below the release force",
    )
    add_robot_arguments(p)
    add_record_argument(p, d.record)
    p.add_argument("--quiet", action="store_true", help="no progress display")


def _at_least_one(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text}: a whole number of cycles, at least 1")
    return value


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
        release_cycles=args.release_cycles,
        robot=args.robot,
        overrides=parse_settings(args.set),
        record=args.record,
    )


def run_as_sweep(args: argparse.Namespace, experiment: int, conditions: list, out: Path, **kw):
    """`run_experiment` as a sweep, under its progress bar over the sessions (none with
    --quiet): the summary and the sweep's report. First the kernels' warm-up (`warm_up`), so
    that a fresh install's compilation is told line by line before the bar, and happens once
    (the sweep's workers load it from the cache)."""
    settings = session_settings(args, conditions[0].model)
    warm_up(settings)
    return run_experiment(experiment, conditions, settings, out, quiet=args.quiet, **kw)


def run(args: argparse.Namespace) -> int:
    models = model_names(args.models)
    out = Path(args.out) if args.out else stamped(f"experiment{args.number}")
    conditions = grid(args.number, models, tuple(args.w) if args.w else None, args.seeds)
    print(
        f"experiment {args.number}: {len(conditions)} sessions of {args.steps} planner steps "
        f"-> {out}"
    )
    summary, report = run_as_sweep(args, args.number, conditions, out, **where(args))
    print(summary_text(summary))
    files = f"attempts: {out / 'attempts.csv'}; summary: {out / 'summary.json'}"
    print(f"{files}; {figures_text(summary)}")
    return tell_failures(report.failed)


def figures_text(summary: dict) -> str:
    """The figures written, or that none was and why."""
    figures = summary["figures"]
    return "figures: " + (", ".join(figures) or "none (no attempt made a transition)")


def tell_failures(failed: list[dict]) -> int:
    """Say which sessions failed and why, a line each; the exit code: 1 when one did."""
    for f in failed:
        print(f"failed: session {f['name']}: {f['error']}")
    return 1 if failed else 0
