"""`torobo interact`: guide the simulated Torobo yourself. The trained PV-RNN (default: the
bundled paper model 1) drives the shoulders and elbows in MuJoCo's interactive viewer, in real
time. Double-click a hand to select it, then hold Ctrl and drag with the right mouse button to
pull it: the robot feels the pull only through its joint torque sensors, as it feels the
scripted experimenter. The viewer shows w^i and a strip of KL, prediction error and excess
torque; keys 1, 2, 3 set w^i to 0.01, 0.05, 0.1, [ and ] halve and double it. Close the
viewer or press Ctrl-C to stop; the run is recorded into OUT (`torobo view OUT` plots it).
Needs a display."""

from __future__ import annotations

import argparse
import datetime
from pathlib import Path

from torobo.configs import DEFAULT_MODEL
from torobo.tools.cli.inputs import (
    add_record_argument,
    add_rerun_argument,
    add_robot_arguments,
    parse_settings,
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "interact", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--model", default=str(DEFAULT_MODEL), help="PV-RNN checkpoint")
    p.add_argument("--w", type=float, default=0.01, help="meta-prior w^i at the start")
    p.add_argument("--duration", type=float, default=600.0, help="longest run [s of robot time]")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise and regression")
    add_robot_arguments(p)
    add_record_argument(p, "compact")
    add_rerun_argument(p)
    p.add_argument("--out", default=None, help="run folder; default: runs/interact-<date>-<time>")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from torobo.hal.mujoco.render import has_display
    from torobo.tools.interaction.errors import InteractionError
    from torobo.tools.interaction.interact import interact
    from torobo.tools.interaction.session import SessionSettings

    if not has_display():
        raise InteractionError(
            "torobo interact needs a display for MuJoCo's viewer (DISPLAY or WAYLAND_DISPLAY "
            "is unset); without one, `torobo demo` shows the scripted experimenter"
        )
    settings = SessionSettings(
        model=args.model,
        w=args.w,
        seed=args.seed,
        robot=args.robot,
        overrides=parse_settings(args.set),
        record=args.record,
    )
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    folder = Path(args.out) if args.out else Path("runs") / f"interact-{stamp}"
    hooks = None
    if args.rerun:
        from torobo.tools.view.stream import live_hooks

        def hooks(robot):
            return live_hooks(args.rerun, "torobo interact", robot.config)

    print(f"interact: {args.model} at w^i = {args.w:g}; recording into {folder}", flush=True)
    result = interact(settings, args.duration, folder, extra_hooks=hooks)
    print(result.run.summary())
    return 0 if result.run.status != "fault" else 1
