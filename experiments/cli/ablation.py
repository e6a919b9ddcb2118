"""``nearlimit ablation``: from the paper's algorithm to our defaults, one change at a time."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def _cmd_ablation(args: argparse.Namespace) -> int:
    from experiments.ablation import ablation_table, rows_to_json, run_ablation

    rows = run_ablation(args.planners, args.workers)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    table = ablation_table(rows)
    (out / "ablation.json").write_text(json.dumps(rows_to_json(rows), indent=2) + "\n")
    (out / "ablation.md").write_text(table + "\n")
    print(table)
    print(f"wrote ablation.json and ablation.md in {out}")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """``ablation`` with its options."""
    ablation = sub.add_parser(
        "ablation",
        help="from the paper's algorithm to our defaults, one change at a time (README)",
    )
    ablation.add_argument("--planners", nargs="+", default=["nlp", "scp"], help="planner names")
    ablation.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    ablation.add_argument("--out", default="out/ablation", help="directory for the table")
    ablation.set_defaults(func=_cmd_ablation)
