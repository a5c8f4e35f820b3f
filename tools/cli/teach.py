"""`torobo teach`: kinaesthetic teaching. The robot is made compliant (planner off, k_r = 0:
the target law only yields to the excess torque) and records its planner joints at the
planner rate while the simulated experimenter moves the arms through movement patterns
(scripted along the teaching spec's patterns; `torobo.tools.interaction.teaching`). The
recording is saved as teaching data that `torobo train` accepts.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from torobo.configs import DEFAULT_MODEL, DEFAULT_ROBOT
from torobo.pvrnn.errors import DataError
from torobo.tools.cli.inputs import load_spec, parse_settings, stamped


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "teach",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--patterns",
        default="AABBCCDD",
        help="the cycles to teach, one pattern letter per cycle",
    )
    p.add_argument(
        "--spec",
        default=None,
        help="teaching spec (.json/.yaml) of the patterns; default: the bundled "
        "model's, i.e. the paper's",
    )
    p.add_argument("--out", default=None, help="teaching data .npz; default: out/teach-<stamp>.npz")
    p.add_argument("--robot", default=str(DEFAULT_ROBOT), help="robot YAML")
    p.add_argument(
        "--stiffness",
        type=float,
        default=600.0,
        help="experimenter hand stiffness [N/m] (a firm teaching grip)",
    )
    p.add_argument("--damping", type=float, default=30.0, help="experimenter hand damping [N s/m]")
    p.add_argument(
        "--force-limit", type=float, default=40.0, help="experimenter force limit per hand [N]"
    )
    p.add_argument("--seed", type=int, default=0, help="sensor noise seed")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a robot YAML setting (repeatable)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from torobo.hal.mujoco import HandImpedance  # deferred: the simulation and the network
    from torobo.pvrnn.checkpoint import load_model
    from torobo.pvrnn.spec import TeachingSpec
    from torobo.tools.cli.progress import LoopBar, bars
    from torobo.tools.interaction.teaching import teach, teaching_seconds

    if args.spec:
        spec = load_spec(args.spec)
    else:
        bundled = load_model(DEFAULT_MODEL).spec
        assert bundled is not None  # the bundled model carries the spec it was taught
        spec = TeachingSpec.from_dict(bundled)
    out = Path(args.out) if args.out else stamped("teach").with_suffix(".npz")
    if out.suffix != ".npz":
        raise DataError(f"--out {out}: teaching data is an .npz file, e.g. {out}.npz")
    with bars(quiet=args.quiet) as progress:
        seconds = teaching_seconds(len(args.patterns), spec.step_s, spec)
        bar = LoopBar(progress, f"teaching {args.patterns}", seconds)
        taught = teach(
            spec,
            args.patterns,
            HandImpedance(args.stiffness, args.damping, args.force_limit),
            out.with_name(out.stem + "-recording"),
            robot=args.robot,
            seed=args.seed,
            overrides=parse_settings(args.set),
            progress=bar,
        )
        bar.finish()
    taught.data.save(out)
    print(
        f"taught {len(args.patterns)} cycles ({args.patterns}), {len(taught.data.angles[0])} "
        f"steps; the compliant robot followed the scripted hands to {taught.rms:.3f} rad RMS -> "
        f"{out} (recording: {taught.recording}); train with: torobo train {out} --out RUN"
    )
    return 0
