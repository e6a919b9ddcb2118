"""``nearlimit run`` (one planner in closed loop on a scenario) and ``nearlimit compare``
(several planners on one scenario)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from experiments.cli.loop import rerun_path, run_one, write_trace
from experiments.cli.run_options import add_run_options, scenario_from


def _cmd_run(args: argparse.Namespace) -> int:
    from experiments.comparison import resolve_envelope
    from experiments.plots import plot_comparison
    from experiments.tables import summary_table
    from limit.lap import limit_lap
    from nearlimit.qss import qss_profile

    scenario = scenario_from(args)
    result, summary = run_one(
        scenario, args.planner, args, rerun_path(args, args.planner, several=False)
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary.to_dict(), indent=2) + "\n")
    write_trace(result, out / "trace.csv")
    envelope = resolve_envelope(args.envelope).scaled(scenario.mu)
    figures = plot_comparison(
        {args.planner: result},
        qss_profile(scenario.path, envelope, scenario.start_speed),
        envelope.beta,
        out,
        limit_lap(scenario.path, scenario.mu, scenario.start_speed).profile,
    )
    print(summary_table([summary]))
    print(f"wrote {out / 'summary.json'}, {out / 'trace.csv'} and {len(figures)} figures in {out}")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from experiments.comparison import resolve_envelope
    from experiments.planners import compared_planners
    from experiments.plots import plot_comparison
    from experiments.tables import summary_table
    from limit.lap import limit_lap
    from nearlimit.qss import qss_profile

    scenario = scenario_from(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results, summaries = {}, []
    planners = args.planners or compared_planners()
    for name in planners:
        result, summary = run_one(
            scenario, name, args, rerun_path(args, name, several=len(planners) > 1)
        )
        results[name] = result
        summaries.append(summary)
        (out / f"summary_{name}.json").write_text(json.dumps(summary.to_dict(), indent=2) + "\n")
        write_trace(result, out / f"trace_{name}.csv")
    envelope = resolve_envelope(args.envelope).scaled(scenario.mu)
    qss = qss_profile(scenario.path, envelope, scenario.start_speed)
    limit = limit_lap(scenario.path, scenario.mu, scenario.start_speed)
    figures = plot_comparison(results, qss, envelope.beta, out, limit.profile)
    (out / "comparison.json").write_text(
        json.dumps([s.to_dict() for s in summaries], indent=2) + "\n"
    )
    print(f"{scenario.name}: QSS lap {qss.lap_time:.1f} s, limit lap {limit.lap_time:.1f} s")
    if scenario.obstacles:
        print(_offline_line(scenario, summaries))
    print(summary_table(summaries))
    print(
        f"wrote comparison.json, per-planner summaries and traces, and {len(figures)} figures in {out}"
    )
    return 0


def _offline_line(scenario, summaries) -> str:
    """The compare header's obstacle-aware minimum time and each finished lap's ratio to it."""
    from experiments.comparison import scenario_offline_lap

    offline = scenario_offline_lap(scenario)
    if offline.trajectory is None:
        return f"{scenario.name}: no obstacle-aware trajectory: {offline.message}"
    ratios = ", ".join(
        f"{s.planner} {s.sim_time_s / offline.lap_time:.2f}x" for s in summaries if s.finished
    )
    return (
        f"{scenario.name}: obstacle-aware minimum time {offline.lap_time:.1f} s "
        f"(limit.offline); finished laps over it: {ratios or 'none'}"
    )


def add_commands(sub: argparse._SubParsersAction) -> None:
    """``run`` and ``compare`` with their options."""
    from experiments.planners import AVAILABLE

    run = sub.add_parser("run", help="run one planner in closed loop on a scenario")
    add_run_options(run)
    run.add_argument(
        "--planner",
        default="nlp",
        help=f"planner: {', '.join(AVAILABLE)}",
    )
    run.add_argument(
        "--out", default="out/run", help="directory for summary.json, trace.csv and the figures"
    )
    run.set_defaults(func=_cmd_run)

    compare = sub.add_parser(
        "compare", help="run several planners on one scenario and compare them"
    )
    add_run_options(compare)
    compare.add_argument(
        "--planners",
        nargs="+",
        help="planner names (default: nlp scp kinematic qss-tracker, and reactive when the "
        "[commonroad] extra is installed)",
    )
    compare.add_argument(
        "--out", default="out/compare", help="directory for the table, traces and figures"
    )
    compare.set_defaults(func=_cmd_compare)
