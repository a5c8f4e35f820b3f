"""`torobo sweep SWEEP.yaml`: a grid of interaction sessions or training runs (docs/sweep.md),
each a Ray task, on a local Ray on this machine's cores (loopback only) or on the cluster at
--address; --serial (or without Ray installed) runs them one by one in this process, with
the same results.

Every finished task is journaled in OUT; a rerun with the same OUT skips what is done and
resumes an interrupted sweep. Sessions give OUT/attempts.csv (and .parquet), summary.json
grouped by --by, and the figures; trainings give OUT/trainings.csv (and .parquet) with each
run's final losses and, with generate_steps, its transition MAE.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from torobo.tools.interaction.statistics import summary_text
from torobo.tools.sweep.errors import SweepError
from torobo.tools.sweep.experiments import brief, check_sessions, finish_sessions
from torobo.tools.sweep.runner import backend, run_sweep
from torobo.tools.sweep.spec import MAX_TASKS, load_sweep


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("file", help="the sweep's YAML (docs/sweep.md)")
    add_where_arguments(p)
    p.add_argument("--out", default=None, help="output folder (default out/sweep-<file name>)")
    p.add_argument(
        "--max-tasks",
        type=int,
        default=MAX_TASKS,
        help="run a grid of up to this many tasks (larger ones are refused: a list too many "
        "multiplies the grid)",
    )
    p.add_argument(
        "--by",
        default=None,
        help="the parameter the summary and figures of sessions group by (default: the first "
        "one swept over several values, else w)",
    )
    p.set_defaults(func=run)


def add_where_arguments(p: argparse.ArgumentParser) -> None:
    """Where the tasks run: shared by `sweep` and `experiment`."""
    p.add_argument("--serial", action="store_true", help="run the tasks one by one in this process")
    p.add_argument(
        "--address",
        default=None,
        help="join the Ray cluster at this address (`ray start --head` prints it) instead of "
        "starting a local one",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="CPUs of the local Ray (default: this machine's cores)",
    )


def where(args: argparse.Namespace) -> dict:
    """`backend`'s options from the command line."""
    if args.workers is not None and args.workers < 1:
        raise SweepError(f"--workers {args.workers}: give at least 1")
    return {"serial": args.serial, "address": args.address, "workers": args.workers}


def run(args: argparse.Namespace) -> int:
    table, tasks = load_sweep(args.file, args.max_tasks)
    out = Path(args.out) if args.out else Path("out") / f"sweep-{Path(args.file).stem}"
    if table == "attempts":
        check_sessions(tasks)
    kind = "sessions" if table == "attempts" else "training runs"
    print(f"sweep {args.file}: {len(tasks)} {kind} -> {out}")
    with backend(out, **where(args)) as b:
        report = run_sweep(tasks, out, table, b, describe=brief if table == "attempts" else None)
    print(
        f"{report.ran} run now, {report.skipped} done before, {len(report.failed)} failed; "
        f"{report.seconds:.0f} s on {report.workers} workers"
    )
    for f in report.failed:
        print(f"failed: {f['name']} ({f['key']}): {f['error']}")
    if table == "attempts":
        factor = args.by or default_factor(report.rows)
        summary = finish_sessions(out, report.rows, factor, f"by {factor}", f"by_{factor}.png")
        print(summary_text(summary))
    else:
        print(training_text(report.rows))
    print(f"table: {out / f'{table}.csv'} (and .parquet)")
    return 1 if report.failed else 0


def default_factor(rows: list[dict]) -> str:
    """The first session parameter other than the model whose value differs between the
    rows; else `model` if several; else `w`."""
    params = list(rows[0])[: list(rows[0]).index("model_path")] if rows else []
    varied = [k for k in params if len({repr(r[k]) for r in rows}) > 1]
    return next((k for k in varied if k != "model"), varied[0] if varied else "w")


def training_text(rows: list[dict]) -> str:
    """Each run's epoch, final losses and (when analysed) its transition MAE."""
    lines = [f"{'run':>20} {'epoch':>7} {'loss':>10} {'pred_error':>11} {'MAE [pp]':>16}"]
    for r in rows:
        mae = f"{r['mae_pp']:.2f} +- {r['mae_se_pp']:.2f}" if "mae_pp" in r else "-"
        lines.append(
            f"{r['run']:>20} {r['epoch']:>7} {r.get('loss', float('nan')):>10.4g} "
            f"{r.get('pred_error', float('nan')):>11.4g} {mae:>16}"
        )
    return "\n".join(lines)
