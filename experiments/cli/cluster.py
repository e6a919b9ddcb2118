"""Where a sweep's cells run (``nearlimit sweep`` and ``scenario evaluate``): the options
naming the Dask cluster, and running the cells on it."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from experiments.cli import options


def add_cluster_options(parser: argparse.ArgumentParser, default_workers: int | None) -> None:
    """``--workers``, ``--scheduler`` and ``--retry-errors``."""
    parser.add_argument(
        "--workers",
        type=options.workers,
        default=default_workers,
        help="worker processes of the local Dask cluster (default: "
        f"{default_workers or 'the number of cores'})",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="the address of an existing Dask scheduler (e.g. tcp://host:8786) instead of a "
        "local cluster",
    )
    parser.add_argument(
        "--retry-errors",
        action="store_true",
        help="run again the cells whose row in results.jsonl is an error",
    )


def run_sweep_cells(tasks, out: Path, args: argparse.Namespace) -> int:
    """Run the cells not in ``out``'s table yet on the cluster the options name; 0, or 130
    when interrupted (the rows written so far stay)."""
    from experiments.sweep import RESULTS, open_client, run_sweep

    where = args.scheduler or f"{args.workers or os.cpu_count()} local worker processes"
    try:
        with open_client(args.workers, args.scheduler) as client:
            run = run_sweep(tasks, out, client, retry_errors=args.retry_errors)
    except KeyboardInterrupt:
        print(
            f"\ninterrupted: the rows written so far are in {out / RESULTS}; the same command resumes",
            file=sys.stderr,
        )
        return 130
    print(
        f"{run.cells} cells on {where}: {run.skipped} already in {out / RESULTS}, "
        f"ran {run.ran} ({run.failed} failed)"
    )
    return 0
