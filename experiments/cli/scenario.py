"""``nearlimit scenario``: random scenario files (``random``), their evaluation over many
seeds (``evaluate``, a front end on the sweep) and CommonRoad export (``export``)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from experiments.cli import options
from experiments.cli.cluster import add_cluster_options, run_sweep_cells


def _cmd_scenario_random(args: argparse.Namespace) -> int:
    from experiments.random_scenario import (
        RandomScenarioError,
        random_scenario,
        write_scenario_toml,
    )
    from experiments.scenario import load_scenario

    try:
        data = random_scenario(args.seed, moving=args.moving)
    except RandomScenarioError as err:
        print(f"nearlimit: {err}", file=sys.stderr)
        return 2
    out = Path(args.out or f"out/scenarios/{data['name']}.toml")
    command = f"nearlimit scenario random --seed {args.seed}" + (" --moving" if args.moving else "")
    write_scenario_toml(data, out, header=f"Written by `{command}`.\n{data['description']}")
    scenario = load_scenario(out)
    moving = sum(o.moving for o in scenario.obstacles)
    print(
        f"wrote {out}: {scenario.name}, path {scenario.path.length:.1f} m "
        f"({len(data['segment'])} segments), {len(scenario.obstacles)} obstacles "
        f"({moving} moving), start {scenario.start_speed} m/s, half width {scenario.half_width} m"
    )
    return 0


def _cmd_scenario_export(args: argparse.Namespace) -> int:
    from experiments.scenario import commonroad_support, load_scenario

    scenario = load_scenario(args.scenario)
    commonroad_support(args.commonroad).export_commonroad(scenario, args.commonroad)
    moving = sum(o.moving for o in scenario.obstacles)
    print(
        f"wrote {args.commonroad}: {scenario.name} as CommonRoad, path {scenario.path.length:.1f} m, "
        f"half width {scenario.half_width} m, {len(scenario.obstacles)} obstacles ({moving} moving)"
    )
    return 0


def _cmd_scenario_evaluate(args: argparse.Namespace) -> int:
    from experiments.random_eval import evaluation_sweep, planner_table, result_of, runs_table
    from experiments.sweep import RESULTS, cell_tasks, latest_rows, read_rows, row_key

    moving = {"no": [False], "yes": [True], "both": [False, True]}[args.moving]
    tasks = cell_tasks(evaluation_sweep(args.seeds, moving, args.mu, args.planners))
    out = Path(args.out)
    print(f"{len(tasks)} runs")
    status = run_sweep_cells(tasks, out, args)
    if status:
        return status
    by_key = {row_key(row): row for row in latest_rows(read_rows(out / RESULTS))}
    results = [result_of(by_key[task.key]) for task in tasks]
    runs, planners = runs_table(results), planner_table(results)
    (out / "runs.txt").write_text(runs + "\n")
    (out / "planners.txt").write_text(planners + "\n")
    rows = [{**vars(r.cell), **{k: v for k, v in vars(r).items() if k != "cell"}} for r in results]
    (out / "results.json").write_text(json.dumps(rows, indent=2) + "\n")
    print(runs)
    print()
    print(planners)
    print(f"wrote runs.txt, planners.txt and results.json (and the sweep's {RESULTS}) in {out}")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """``scenario`` and its sub-commands ``evaluate``, ``random`` and ``export``."""
    from experiments.planners import AVAILABLE

    scenario = sub.add_parser("scenario", help="scenario files")
    scenario_sub = scenario.add_subparsers(dest="scenario_command", required=True)
    evaluate = scenario_sub.add_parser(
        "evaluate",
        help="run planners on random scenarios (seeds x moving x mu x planner) and count clean runs",
    )
    evaluate.add_argument("seeds", type=options.seeds, help="seeds, e.g. 1-50 or 1,4,9")
    evaluate.add_argument(
        "--moving", choices=("no", "yes", "both"), default="both", help="moving obstacles"
    )
    evaluate.add_argument(
        "--mu", type=options.friction, nargs="+", default=[1.0], help="road frictions"
    )
    evaluate.add_argument(
        "--planners",
        nargs="+",
        choices=list(AVAILABLE),
        default=["nlp", "scp", "kinematic"],
        help="planner names",
    )
    add_cluster_options(evaluate, default_workers=2)
    evaluate.add_argument(
        "--out", default="out/evaluate", help="directory for the tables and results.jsonl"
    )
    evaluate.set_defaults(func=_cmd_scenario_evaluate)
    random = scenario_sub.add_parser(
        "random",
        help="write a random scenario (a path of straights, arcs and Bezier turns; obstacles "
        "that always leave a 2.8 m passing gap)",
    )
    random.add_argument(
        "--seed",
        type=options.seed,
        required=True,
        help="random seed (the same seed, the same file)",
    )
    random.add_argument(
        "--moving",
        action="store_true",
        help="about a third of the obstacles move (along the path, or drifting slowly)",
    )
    random.add_argument(
        "--out", metavar="FILE", help="TOML file to write (default out/scenarios/NAME.toml)"
    )
    random.set_defaults(func=_cmd_scenario_random)
    export = scenario_sub.add_parser(
        "export", help="write a scenario as a CommonRoad XML file (the commonroad extra)"
    )
    export.add_argument("scenario", help="built-in scenario or scenario TOML file")
    export.add_argument(
        "--commonroad", metavar="FILE.xml", required=True, help="the CommonRoad file to write"
    )
    export.set_defaults(func=_cmd_scenario_export)
