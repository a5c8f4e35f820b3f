"""`torobo regress [MODEL] DATA --out FILE.npz`: online error regression along a recorded
sequence, predicting each next step. Saves, named as the planner's recordings name them:
`observed` and `prediction` (steps, joints) [rad] with `joint_names` (row t of the prediction
is for step t + 1), `prediction_error` (the window's mean after regression) and `step_error`
[nats], `kl_layer1`, `kl_layer2`, ... [nats], and `units` (JSON: each array's unit)."""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from torobo.configs import DEFAULT_MODEL
from torobo.pvrnn import dataset
from torobo.pvrnn.analysis import switch_lags
from torobo.pvrnn.checkpoint import load_model
from torobo.pvrnn.errors import DataError, RegressionError
from torobo.pvrnn.fast import DTYPES, ENGINES
from torobo.pvrnn.regression import RegressionSettings, regress_sequence


def register(sub: argparse._SubParsersAction) -> None:
    d = RegressionSettings()
    p = sub.add_parser(
        "regress", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument(
        "paths",
        nargs="+",
        metavar="[MODEL] DATA",
        help="checkpoint (.safetensors) or run directory (if only DATA is given: the bundled "
        "paper model 1), then teaching data .npz or .csv recording",
    )
    p.add_argument("--out", required=True, help="output .npz")
    p.add_argument("--sequence", type=int, default=0, help="which sequence of DATA")
    p.add_argument("--steps", type=int, default=None, help="only the first STEPS planner steps")
    p.add_argument("--window", type=int, default=d.window, help="past window [planner steps]")
    p.add_argument(
        "--iterations",
        type=int,
        default=d.iterations,
        help="Adam updates per planner step",
    )
    p.add_argument("--lr", type=float, default=d.lr, help="Adam learning rate")
    p.add_argument(
        "--w", default=None, help="meta-prior w per layer, comma separated; default: trained"
    )
    p.add_argument(
        "--proposal",
        type=float,
        default=None,
        help="the proposal factor r in (0, 1) (a second regression at r w; the interaction "
        "uses 0.1); default: plain error regression",
    )
    p.add_argument(
        "--switches",
        action="store_true",
        help="regress every sequence of labelled teaching data and report, per switch of "
        "pattern, the cycles until the one-step prediction followed (JSON to --out)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the noise")
    p.add_argument(
        "--engine",
        choices=list(ENGINES),
        default=d.engine,
        help="fast: compiled kernels; reference: torch autograd (same numbers, slower)",
    )
    p.add_argument(
        "--dtype",
        choices=list(DTYPES),
        default=d.dtype,
        help="floating-point type of the regression",
    )
    p.set_defaults(func=run)


UNITS = {"observed": "rad", "prediction": "rad", "prediction_error": "nats", "step_error": "nats"}


def run(args: argparse.Namespace) -> int:
    if len(args.paths) > 2:
        raise DataError(f"give [MODEL] DATA, got {len(args.paths)} paths: {args.paths}")
    model_path, data_path = args.paths if len(args.paths) == 2 else (DEFAULT_MODEL, args.paths[0])
    model = load_model(model_path)
    data = dataset.load(data_path)
    if not 0 <= args.sequence < data.n_sequences:
        raise DataError(f"--sequence must be in [0, {data.n_sequences - 1}] for {data_path}")
    angles = data.sequence(args.sequence)[: args.steps]
    try:
        w = None if args.w is None else tuple(float(x) for x in args.w.split(","))
    except ValueError:
        raise RegressionError(f"--w {args.w}: give one number per layer, comma separated") from None
    settings = RegressionSettings(
        window=args.window,
        iterations=args.iterations,
        lr=args.lr,
        seed=args.seed,
        w=w,
        engine=args.engine,
        dtype=args.dtype,
        proposal=args.proposal,
    )
    if args.switches:
        return _switches(model, data, settings, args)
    t0 = time.perf_counter()
    out = regress_sequence(model, angles, settings)
    seconds = time.perf_counter() - t0
    rms = float(np.sqrt(np.mean((out["prediction"][:-1] - angles[1:]) ** 2)))
    kl = {f"kl_layer{i + 1}": out["kl"][:, i] for i in range(out["kl"].shape[1])}
    arrays = {
        "observed": angles,
        "prediction": out["prediction"],
        "joint_names": np.array(model.cfg.joint_names),
        "prediction_error": out["error"],
        "step_error": out["step_error"],
        **kl,
    }
    units = {**UNITS, **dict.fromkeys(kl, "nats")}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "wb") as f:
        np.savez_compressed(f, **arrays, units=np.array(json.dumps(units)))  # type: ignore[arg-type]  # numpy's stub: a key could be allow_pickle
    print(
        f"{len(angles)} steps in {seconds:.1f} s ({1e3 * seconds / len(angles):.1f} ms/step); "
        "one-step prediction "
        f"RMS error {rms:.4f} rad, mean step error {np.nanmean(out['step_error']):.4f} -> "
        f"{args.out}"
    )
    return 0


def _switches(model, data, settings: RegressionSettings, args: argparse.Namespace) -> int:
    """Every sequence's switches: the cycles until the prediction followed (`switch_lags`)."""
    if data.cycle_labels is None:
        raise DataError(f"{args.paths[-1]}: --switches needs teaching data with cycle labels")
    spec = data.spec
    lags: list[int | None] = []
    for k in range(data.n_sequences):
        angles = data.sequence(k)[: args.steps]
        out = regress_sequence(model, angles, replace(settings, seed=settings.seed + k))
        labels = data.cycle_labels[k][: len(angles) // spec.cycle_length]
        lags += switch_lags(out["prediction"], angles, labels, spec.cycle_length)
    within = {n: sum(1 for x in lags if x is not None and x < n) for n in (1, 2)}
    summary = {
        "switches": len(lags),
        "followed_in_first_cycle": within[1],
        "followed_within_2_cycles": within[2],
        "never": sum(1 for x in lags if x is None),
        "lags": lags,
        "settings": {"w": settings.w, "proposal": settings.proposal},
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(summary, indent=2))
    print(
        f"{len(lags)} switches: the prediction followed within 2 cycles in {within[2]} "
        f"({within[1]} in the first), never in {summary['never']} -> {args.out}"
    )
    return 0
