"""``nearlimit bench``: the plant's real-time factor and the planners' solve times."""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import asdict
from pathlib import Path


def _strict_json(value):
    """``value`` with every NaN or infinite float replaced by None (JSON's null), so that strict
    JSON parsers read the report (a converged planner has no cost gap to itself)."""
    if isinstance(value, dict):
        return {key: _strict_json(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_strict_json(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _print_planner_bench(planners: dict, title: str) -> None:
    """One table of :func:`experiments.bench.bench_planners`: plan() alone and the whole
    replanning step (Algorithm 1 + plan())."""
    print(f"\nplanners, {title}")
    print(
        f"{'planner':<22}{'median ms':>10}{'p95 ms':>9}{'e2e med':>9}{'e2e p95':>9}"
        f"{'solver ms':>10}{'iters':>7}{'failures':>9}{'cost gap':>10}"
    )
    for name, row in planners.items():
        gap = "" if row.cost_gap_median != row.cost_gap_median else f"{row.cost_gap_median:10.2%}"
        print(
            f"{name:<22}{row.median_ms:10.2f}{row.p95_ms:9.2f}{row.end_to_end_median_ms:9.2f}"
            f"{row.end_to_end_p95_ms:9.2f}{row.solver_median_ms:10.2f}{row.iterations_median:7.0f}"
            f"{row.failures:9d}{gap:>10}"
        )


def _cmd_bench(args: argparse.Namespace) -> int:
    if args.fits:
        from experiments.reference_fits import fit_table

        print("worst distance between the reference fit and the paper's path, every horizon")
        print(fit_table())
        return 0
    from experiments.bench import bench_plant

    plant = bench_plant(sim_seconds=args.sim_seconds, repeats=args.repeats)
    print("plant (9-DoF, RK4 at 1 ms, stepped every 10 ms)")
    print(f"  real-time factor   {plant.real_time_factor:8.1f} x   (compiled)")
    print(f"  real-time factor   {plant.real_time_factor_vm:8.1f} x   (CasADi VM, same run)")
    print(f"  per 1 ms step      {plant.step_us:8.2f} us")
    from experiments.bench import bench_planners

    request_sets = {}
    if not args.plant_only:
        from experiments.bench import record_closed_loop_requests, record_requests

        request_sets = {
            "planners": ("followed by the converged planner", record_requests()),
            "planners_closed_loop": (
                "met in closed loop by nlp",
                record_closed_loop_requests() if not args.no_closed_loop else [],
            ),
        }
    report = {"plant": asdict(plant)}
    for key, (how, recorded) in request_sets.items():
        planners = bench_planners(args.planners, recorded) if recorded else {}
        report[key] = {name: asdict(row) for name, row in planners.items()}
        if planners:
            scenarios = ", ".join(dict.fromkeys(r.scenario for r in recorded))
            _print_planner_bench(planners, f"{len(recorded)} requests {how} ({scenarios})")
    if args.scp_sweep:
        from experiments.bench import sweep_scp

        report["scp_sweep"] = sweep_scp()
        print(
            f"\nscp sweep (120 recorded requests)\n{'trust weight':>13}{'iterations':>11}{'median ms':>10}{'cost gap':>10}"
        )
        for row in report["scp_sweep"]:
            print(
                f"{row['trust_weight']:13g}{row['iterations']:11d}{row['median_ms']:10.1f}{row['cost_gap_median']:10.2%}"
            )
    if args.json:
        Path(args.json).write_text(json.dumps(_strict_json(report), indent=2, allow_nan=False))
        print(f"wrote {args.json}")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """``bench`` with its options."""
    bench = sub.add_parser("bench", help="benchmark the plant and the planners")
    bench.add_argument("--json", metavar="FILE", help="write the benchmark report as JSON")
    bench.add_argument("--sim-seconds", type=float, default=60.0, help="simulated lap length, s")
    bench.add_argument("--repeats", type=int, default=5, help="repeats (the median is reported)")
    bench.add_argument("--plant-only", action="store_true", help="skip the planner benchmarks")
    bench.add_argument(
        "--planners",
        nargs="+",
        metavar="NAME",
        help="the planners to measure (default: nlp, nlp-converged, kinematic, "
        "kinematic-converged, scp; the converged references are solved too)",
    )
    bench.add_argument(
        "--no-closed-loop",
        action="store_true",
        help="skip the requests recorded in closed loop (the plan-following ones only)",
    )
    bench.add_argument(
        "--fits",
        action="store_true",
        help="only the reference-fit table: the paper's quintic against our spline (README)",
    )
    bench.add_argument(
        "--scp-sweep",
        action="store_true",
        help="also sweep the SCP's trust weight and iteration count",
    )
    bench.set_defaults(func=_cmd_bench)
