"""`torobo analyze FILE`: label the cycles of a movement with the spec's patterns and estimate
the PFSM transition probabilities (the paper's Table TrainEvaluation), as JSON."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from torobo.pvrnn import analysis
from torobo.pvrnn.errors import AnalysisError
from torobo.pvrnn.movement import load_movement as movement_of
from torobo.pvrnn.spec import TeachingSpec
from torobo.tools.cli.inputs import load_spec


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "analyze",
        description="Classify the cycles of generated (torobo generate) or observed movement "
        "(teaching data .npz, .csv recording) with the spec's patterns and estimate the "
        "transition probabilities of its PFSM.",
    )
    p.add_argument("file", help="generated .npz, teaching data .npz or .csv")
    p.add_argument(
        "--spec", default=None, help="teaching spec (.yaml/.json); default: the one in the file"
    )
    p.add_argument("--out", default=None, help="write the JSON result here")
    d = analysis.ClassifierSettings()
    p.add_argument(
        "--tolerance",
        type=float,
        default=d.tolerance,
        help="RMS error [rad] to accept a cycle",
    )
    p.add_argument(
        "--stretch",
        type=float,
        nargs=2,
        default=(d.min_stretch, d.max_stretch),
        metavar=("MIN", "MAX"),
        help="cycle length range relative to the spec's [1]",
    )
    p.add_argument(
        "--amplitude",
        type=float,
        nargs=2,
        default=(d.min_amplitude, d.max_amplitude),
        metavar=("MIN", "MAX"),
        help="amplitude scaling range [1]",
    )
    p.add_argument("--segments", action="store_true", help="include every segment in the JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    sequences, spec, labels = load_movement(Path(args.file), args.spec)
    settings = analysis.ClassifierSettings(args.tolerance, *args.stretch, *args.amplitude)
    result = analysis.analyze_sequences(sequences, spec, settings, labels)
    if not args.segments:
        for r in result["sequences"]:
            r.pop("segments")
    text = json.dumps(result, indent=2)
    if args.out:
        Path(args.out).write_text(text + "\n")
    print(table(result), file=sys.stderr)
    print(text)
    return 0


def load_movement(
    path: Path, spec_path: str | None
) -> tuple[list[np.ndarray], TeachingSpec, np.ndarray | None]:
    """The trajectories (each (T, J) rad), the spec to analyse them with and, for teaching
    data, the pattern label of every cycle (N, C)."""
    movement = movement_of(path)
    embedded, labels = movement.spec, movement.labels
    spec = load_spec(spec_path) if spec_path else embedded
    if spec is None:
        raise AnalysisError(f"{path} carries no teaching spec; give --spec FILE")
    names = movement.joint_names
    if tuple(spec.joint_names) != tuple(names):
        raise AnalysisError(f"{path} has joints {list(names)}, the spec {list(spec.joint_names)}")
    if (
        spec_path
        and labels is not None
        and spec.pattern_names != (embedded.pattern_names if embedded else ())
    ):
        labels = None  # labels index another spec's patterns
    return movement.sequences, spec, labels


def table(result: dict) -> str:
    """The paper's Table TrainEvaluation layout: one column per edge, estimate and target."""
    edges = result["transitions"]["edges"]
    head = "        " + "".join(f"{e['edge']:>10}" for e in edges) + "       MAE"
    est = "estimate" + "".join(f"{e['estimate_pct']:9.1f}%" for e in edges)
    t = result["transitions"]
    est += f"  {t['mae_pp']:5.2f} +- {t['mae_se_pp']:.2f} pp"
    se = "std.err." + "".join(f"{e['se_pp']:9.1f} " for e in edges)
    tgt = "target  " + "".join(f"{e['target_pct']:9.1f}%" for e in edges)
    info = (
        f"{result['cycles']} cycles classified, {result['unclassified_steps']} of "
        f"{result['steps']} steps "
        f"unclassified ({100 * result['unclassified_fraction']:.1f}%)"
    )
    if "label_accuracy" in result:
        info += f", {100 * result['label_accuracy']:.2f}% of labelled cycles correct"
    return "\n".join([info, head, est, se, tgt])

