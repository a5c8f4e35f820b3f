"""`torobo warm-up`: compile the kernels ahead of time. numba compiles them at their first
use and caches them beside the sources; on a fresh install that first use takes a minute or
more (each part still compiles before the loop starts, with a line per group). This command
does it at a time of the user's choosing: a session of one planner step on the bundled robot
and model, which builds every part `torobo run`, `demo` and `experiment` use."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("warm-up", description=__doc__)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from torobo.tools.interaction.session import warm_up  # deferred: the whole stack

    seconds = warm_up()
    print(f"kernels ready for torobo run, demo and experiment ({seconds:.1f} s)")
    return 0
