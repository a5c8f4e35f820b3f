"""`torobo view RUN`: one figure of a run folder (`torobo run`, `torobo demo`'s or an
experiment's sessions, `torobo teach`): the planner joints observed, targeted and predicted,
KL per layer, the prediction error, the excess torque estimated and true, an interaction's
attempts shaded. `--rerun` sends the run to the rerun viewer instead (or saves it to an .rrd
file): the robot's planner joints and hands in 3D with the experimenter's forces as arrows,
every signal as a time series, and the PV-RNN's d per layer projected by PCA to 3 dimensions.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from torobo.controllers.errors import RecordingError
from torobo.tools.cli.inputs import add_rerun_argument


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", description=__doc__)
    p.add_argument("run", help="run folder (holds run.json)")
    p.add_argument("--out", default=None, help="figure file; default: RUN/view.png")
    p.add_argument(
        "--3d",
        dest="space",
        action="store_true",
        help="also draw the rerun view's 3D content as a still figure into RUN/view_3d.png: the "
        "arms at six instants with the hand forces, the PV-RNN's d per layer by PCA",
    )
    add_rerun_argument(p, "the run")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    folder = Path(args.run)
    if not (folder / "run.json").is_file():
        raise RecordingError(f"{folder}: not a run folder (no run.json)")
    if args.rerun:
        from torobo.tools.view.stream import log_run, open_stream

        stream = open_stream(args.rerun, f"torobo view {folder.name}")
        log_run(stream, folder)
        print(f"{folder} -> {stream.where}")
        return 0
    from torobo.tools.view.figure import run_figure, space_figure

    out = run_figure(folder, args.out or folder / "view.png")
    print(f"{folder} -> {out}")
    if args.space:
        print(f"{folder} -> {space_figure(folder, folder / 'view_3d.png')}")
    return 0
