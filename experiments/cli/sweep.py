"""``nearlimit sweep``: every cell of a sweep file on Dask into DIR/results.jsonl, resuming;
``nearlimit sweep report DIR``: its tables and figures."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from experiments.cli.cluster import add_cluster_options, run_sweep_cells


def _cmd_sweep(args: argparse.Namespace) -> int:
    if args.sweep_file == "report":
        return _cmd_sweep_report(args)
    from experiments.sweep import cell_tasks
    from experiments.sweep_file import load_sweep

    if args.directory is not None or args.out is None:
        args.sweep_parser.error("run a sweep as: nearlimit sweep SWEEP.toml --out DIR")
    tasks = cell_tasks(load_sweep(args.sweep_file))
    status = run_sweep_cells(tasks, Path(args.out), args)
    if not status:
        print(f"nearlimit sweep report {args.out} makes the tables and figures")
    return status


def _cmd_sweep_report(args: argparse.Namespace) -> int:
    from experiments.sweep import RESULTS, latest_rows, read_rows
    from experiments.sweep_report import REPORT, report_figures, report_tables

    if args.directory is None or args.out is not None:
        args.sweep_parser.error("report a sweep as: nearlimit sweep report DIR")
    folder = Path(args.directory)
    rows = latest_rows(read_rows(folder / RESULTS))
    if not rows:
        print(
            f"nearlimit: {folder / RESULTS}: no rows (nearlimit sweep SWEEP.toml --out {folder} writes them)",
            file=sys.stderr,
        )
        return 2
    tables = report_tables(rows)
    figures = report_figures(rows, folder)
    images = "\n".join(f"![{f.stem}]({f.name})" for f in figures)
    (folder / REPORT).write_text(f"{tables}\n\n{images}\n")
    print(tables)
    print(f"wrote {REPORT} and {', '.join(f.name for f in figures)} in {folder}")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """``sweep`` (and ``sweep report``) with its options."""
    sweep = sub.add_parser(
        "sweep",
        help="run every cell of a sweep file (scenarios x mu x planners x setups) on Dask into "
        "DIR/results.jsonl, resuming; `nearlimit sweep report DIR` makes its tables and figures",
    )
    sweep.add_argument(
        "sweep_file",
        metavar="SWEEP.toml",
        help='the sweep file (docs/design.md "Sweep file"), or the word report',
    )
    sweep.add_argument(
        "directory", nargs="?", metavar="DIR", help="with report: the sweep's --out directory"
    )
    sweep.add_argument("--out", metavar="DIR", help="directory for results.jsonl (required)")
    add_cluster_options(sweep, default_workers=None)
    sweep.set_defaults(func=_cmd_sweep, sweep_parser=sweep)
