"""`torobo demo`: a short kinaesthetic interaction on the bundled defaults.

The bundled PV-RNN (paper model 1) drives Torobo's shoulders and elbows in MuJoCo through the
control loop; the simulated experimenter holds both hands and three times induces a trained
transition, once with the paper's w^i = 0.01 (the robot's prediction follows the person) and
once with 0.1 (a strong intention: it resists longer and the transition takes more torque),
two sessions of 42 s of robot time, lockstep. Prints a summary table and writes the
recordings, the attempts table, the figures and (where offscreen rendering works) a video of
the first session into OUT.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from torobo.configs import DEFAULT_MODEL
from torobo.hal.errors import RenderingUnavailableError
from torobo.tools.cli.experiment import add_session_arguments, session_settings
from torobo.tools.interaction.errors import InteractionError
from torobo.tools.interaction.experiments import Condition, stamped
from torobo.tools.interaction.statistics import summary_text
from torobo.tools.interaction.video import VideoRecorder
from torobo.tools.sweep.experiments import run_experiment

DEMO = {"steps": 420, "first": 60, "every": 120}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="a short simulated interaction on the bundled defaults (the main job)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_session_arguments(p)
    p.set_defaults(**DEMO)
    p.add_argument("--model", default=str(DEFAULT_MODEL), help="PV-RNN (default: bundled 1)")
    p.add_argument(
        "--w", type=float, nargs="+", default=[0.01, 0.1], help="meta-priors w^i (0.01 0.1)"
    )
    p.add_argument("--out", default=None, help="output folder (default out/demo-<date>-<time>)")
    p.add_argument("--no-video", action="store_true", help="do not render a video")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    out = Path(args.out) if args.out else stamped("demo")
    if len(set(args.w)) != len(args.w):
        raise InteractionError(f"--w {args.w}: each value once")
    conditions = [Condition(args.model, "model", 0, w, "trained") for w in args.w]
    print(
        f"torobo demo: {len(conditions)} sessions of {args.steps} planner steps "
        f"(w^i = {', '.join(f'{w:g}' for w in args.w)}), attempts every {args.every} steps "
        f"from step {args.first} -> {out}"
    )
    recorders: list[VideoRecorder] = []

    base = session_settings(args, args.model)

    def film(task, robot, experimenter):
        if task.name != conditions[0].key or args.no_video:
            return []
        recorder = VideoRecorder(
            robot,
            experimenter,
            control_rate_hz=robot.config.control.rate_hz,
            planner_every=robot.config.planner_period_ticks,
            start=max(0, args.first - 20),
        )
        recorders.append(recorder)
        return [recorder]

    try:
        summary, _ = run_experiment(
            1,
            conditions,
            base,
            out,
            extra_hooks=film,
            fatal=(RenderingUnavailableError,),
            serial=True,
        )
    except RenderingUnavailableError as exc:
        print(f"no video: {exc}\nrunning again without it")
        summary, _ = run_experiment(1, conditions, base, out, serial=True)
        recorders.clear()
    print(summary_text(summary))
    if recorders and recorders[0].frames:
        video = recorders[0].save(out / "video.mp4")
        print(f"video of the first session: {video} ({len(recorders[0].frames)} frames)")
    print(
        f"recordings: {out / 'sessions'}; attempts: {out / 'attempts.csv'}; figures: "
        f"{out / 'experiment1.png'}, {out / 'time_development.png'}; "
        f"{time.perf_counter() - t0:.0f} s in all"
    )
    return 0
