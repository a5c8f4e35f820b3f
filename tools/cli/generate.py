"""`torobo generate [MODEL] --out FILE.npz`: prior generation (free running, no observation)."""

from __future__ import annotations

import argparse
import time

from torobo.configs import DEFAULT_MODEL


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "generate",
        description="Run a trained PV-RNN free from its prior and save the joint trajectory "
        "(one forward pass over all steps: the progress shows the time elapsed, not a share).",
    )
    p.add_argument(
        "model",
        nargs="?",
        default=str(DEFAULT_MODEL),
        help="checkpoint (.safetensors) or run directory",
    )
    p.add_argument("--out", required=True, help="output .npz")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.add_argument("--steps", type=int, default=40_000, help="planner steps to generate")
    p.add_argument("--runs", type=int, default=1, help="independent runs")
    p.add_argument("--seed", type=int, default=0, help="seed of the prior noise")
    p.add_argument(
        "--latents", action="store_true", help="also save d, z, prior mu and sigma per layer"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import torch  # deferred: only where the network runs

    from torobo.pvrnn.checkpoint import load_model, resolve
    from torobo.pvrnn.generation import generate, save_generated
    from torobo.tools.cli.progress import bars

    torch.set_num_threads(1)
    path = resolve(args.model)
    model = load_model(path)
    t0 = time.perf_counter()
    with bars(quiet=args.quiet, counts=False) as progress:
        task = progress.add_task(
            f"generating {args.runs} x {args.steps} steps", total=None, info=""
        )
        gen = generate(
            model, steps=args.steps, seed=args.seed, batch=args.runs, latents=args.latents
        )
        progress.update(task, total=1, completed=1)
    seconds = time.perf_counter() - t0
    save_generated(args.out, gen, model, path, args.seed)
    print(f"generated {args.runs} x {args.steps} steps in {seconds:.1f} s -> {args.out}")
    return 0
