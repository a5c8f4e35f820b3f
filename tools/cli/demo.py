"""`torobo demo`: a short kinaesthetic interaction on the bundled defaults.

The bundled PV-RNN (paper model 1) drives Torobo's shoulders and elbows in MuJoCo through the
control loop; the simulated experimenter holds both hands and three times induces a trained
transition, once with the paper's w^i = 0.01 (the robot's prediction follows the person) and
once with 0.1 (a strong intention: it resists longer and the transition takes more torque),
two sessions of 42 s of robot time, lockstep. Prints a summary table (descriptive: three
attempts per session are too few for tests) and writes the recordings, the attempts table,
the figures and (where offscreen rendering works) a video of the first session into OUT; the
video's rendering is announced with its cost, measured on the first frame.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from torobo.configs import DEFAULT_MODEL
from torobo.hal.errors import RenderingUnavailableError
from torobo.tools.cli.experiment import (
    add_session_arguments,
    figures_text,
    run_as_sweep,
    tell_failures,
)
from torobo.tools.cli.inputs import add_rerun_argument, stamped
from torobo.tools.interaction.errors import InteractionError
from torobo.tools.interaction.statistics import summary_text
from torobo.tools.interaction.video import VideoRecorder
from torobo.tools.sweep.experiments import Condition

DEMO = {"steps": 420, "first": 60, "every": 120}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_session_arguments(p)
    p.set_defaults(**DEMO)
    p.add_argument("--model", default=str(DEFAULT_MODEL), help="PV-RNN checkpoint")
    p.add_argument("--w", type=float, nargs="+", default=[0.01, 0.1], help="meta-priors w^i")
    p.add_argument("--out", default=None, help="output folder; default: out/demo-<date>-<time>")
    p.add_argument("--no-video", action="store_true", help="do not render a video")
    add_rerun_argument(p)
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

    keys = [c.key for c in conditions]

    def hooks(task, robot, experimenter):
        index = keys.index(task.name)
        extra = []
        if args.rerun:
            from torobo.tools.view.stream import live_hooks

            key = conditions[index].key
            target = args.rerun
            if target != "spawn":  # a file per session: FILE-<session>.rrd
                target = str(Path(target).with_name(f"{Path(target).stem}-{key}.rrd"))
            extra += live_hooks(target, f"torobo demo {key}", robot.config, experimenter)
        if index or args.no_video:
            return extra
        recorder = VideoRecorder(
            robot,
            experimenter,
            control_rate_hz=robot.config.control.rate_hz,
            planner_every=robot.config.planner_period_ticks,
            start=max(0, args.first - 20),
        )
        frames = recorder.frames_in(args.steps)
        print(
            f"rendering a video of the first session: {frames} frames at "
            f"{recorder.frame_s:.2f} s each (the first, measured) adds about "
            f"{frames * recorder.frame_s:.0f} s; --no-video skips it"
        )
        recorders.append(recorder)
        return [*extra, recorder]

    # in this process (the hooks), a missing renderer ending the sweep, not failing a session
    where = {"extra_hooks": hooks, "fatal": (RenderingUnavailableError,), "serial": True}
    try:
        summary, report = run_as_sweep(args, 1, conditions, out, **where)
    except RenderingUnavailableError as exc:
        print(f"no video: {exc}\nrunning again without it")
        args.no_video = True
        summary, report = run_as_sweep(args, 1, conditions, out, **where)
        recorders.clear()
    print(summary_text(summary, tests=False))
    if recorders and recorders[0].frames:
        t = time.perf_counter()
        video = recorders[0].save(out / "video.mp4")
        print(
            f"video of the first session: {video} ({len(recorders[0].frames)} frames, "
            f"{recorders[0].render_s:.0f} s rendering, {time.perf_counter() - t:.0f} s encoding)"
        )
    print(
        f"recordings: {out / 'sessions'}; attempts: {out / 'attempts.csv'}; "
        f"{figures_text(summary)}; {time.perf_counter() - t0:.0f} s in all"
    )
    return tell_failures(report.failed)
