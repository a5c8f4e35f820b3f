"""`torobo dataset`: write the teaching data of a spec (the paper's by default), print the
bundled spec, or check a recording."""

from __future__ import annotations

import argparse
import json

import numpy as np

from torobo.pvrnn import dataset
from torobo.pvrnn.errors import PvrnnError
from torobo.pvrnn.spec import PAPER_SPEC_PATH
from torobo.tools.cli.inputs import load_spec


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "dataset",
        description="Generate teaching data from a spec (patterns + PFSM, YAML or JSON; default: "
        "the paper's), or print the bundled spec to start your own, or check a data file.",
    )
    p.add_argument("--spec", default=None, help="teaching spec (.yaml/.json); default: the paper's")
    p.add_argument("--out", default=None, help="write the data here (.npz)")
    p.add_argument("--sequences", type=int, default=10, help="number of sequences")
    p.add_argument("--cycles", type=int, default=200, help="cycles per sequence")
    p.add_argument("--seed", type=int, default=0, help="seed of the PFSM draws")
    p.add_argument(
        "--print-spec", action="store_true", help="print the bundled paper spec (JSON) and exit"
    )
    p.add_argument(
        "--check",
        metavar="FILE",
        default=None,
        help="load a data file (.npz/.csv) and summarise it",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.print_spec:
        print(PAPER_SPEC_PATH.read_text(), end="")
        return 0
    if args.check:
        print(summary(dataset.load(args.check)))
        return 0
    if args.out is None:
        raise PvrnnError("give --out FILE.npz (or --print-spec, or --check FILE)")
    spec = load_spec(args.spec)
    data = dataset.generate(spec, args.sequences, args.cycles, args.seed)
    data.save(args.out)
    print(summary(data))
    print(f"wrote {args.out}")
    return 0


def summary(data: dataset.TeachingData) -> str:
    lines = [
        f"{data.n_sequences} sequences, {int(data.lengths.sum())} steps "
        f"(longest {data.n_steps}), sha256 {data.fingerprint()[:16]}",
        "joints   "
        + ", ".join(
            f"{n} [{lo:.3f}, {hi:.3f}]"
            for n, (lo, hi) in zip(data.joint_names, data.joint_ranges, strict=True)
        ),
    ]
    if data.spec is not None and data.cycle_labels is not None:
        names = data.spec.pattern_names
        counts = np.bincount(
            data.cycle_labels[data.cycle_labels >= 0].ravel(), minlength=len(names)
        )
        lines.append("cycles   " + json.dumps(dict(zip(names, counts.tolist(), strict=True))))
    return "\n".join(lines)
