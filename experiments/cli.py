"""The ``nearlimit`` command line."""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import sys
from dataclasses import asdict
from pathlib import Path

logger = logging.getLogger("nearlimit")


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


def _cmd_envelope_identify(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from experiments.envelope_figures import plot_all
    from identification.fit import fit_envelope
    from identification.sampling import IdentificationConfig, sample_accelerations
    from nearlimit import __version__
    from sim.vehicle import VehicleParams

    defaults = IdentificationConfig()
    per_speed = max(args.samples // len(defaults.speeds), 1)
    config = IdentificationConfig(samples_per_speed=per_speed, seed=args.seed)
    vehicle = VehicleParams()
    total = per_speed * len(config.speeds)
    with tqdm(total=total, unit="sample", desc="sampling the plant") as bar:
        samples = sample_accelerations(
            config, vehicle, mu=args.mu, workers=args.workers, progress=bar.update
        )
    metadata = {
        "vehicle": "BMW 320i (CommonRoad vehicle 2), sim.vehicle.VehicleParams defaults",
        "tire_file": "sim/data/pacejka2006_205_60R15.tir",
        "mu": args.mu,
        "samples": total,
        "samples_per_speed": per_speed,
        "seed": args.seed,
        "hold_time_s": config.hold_time,
        "average_window_s": config.average_window,
        "lateral_speed_ratio": config.lateral_speed_ratio,
        "package_version": __version__,
    }
    fit = fit_envelope(samples, mu=args.mu, metadata=metadata)
    fit.envelope.metadata["fit_per_speed"] = [
        {"speed": p.speed, "boundary_inside": p.boundary_inside, "area_covered": p.area_covered}
        for p in fit.per_speed
    ]
    fit.envelope.metadata["gamma_r2"] = fit.gamma_r2
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fit.envelope.save(out)
    e = fit.envelope
    print(
        f"alpha {e.alpha:.2f}  beta {e.beta:.2f} m/s^2   polygon {e.polygon_a[0][0]:.2f} u_x +- u_y <= {e.polygon_b[0]:.2f}"
    )
    print("a_min(v0) = " + " + ".join(f"{c:+.5f} v0^{i}" for i, c in enumerate(e.a_min_coeffs)))
    print("a_max(v0) = " + " + ".join(f"{c:+.5f} v0^{i}" for i, c in enumerate(e.a_max_coeffs)))
    print(f"gamma {e.gamma:.3f} rad/m (R^2 {fit.gamma_r2:.3f})")
    print(f"{'v_x0 m/s':>9} {'boundary inside':>16} {'area covered':>13}")
    for p in fit.per_speed:
        print(f"{p.speed:9.0f} {p.boundary_inside:16.1%} {p.area_covered:13.1%}")
    print(f"wrote {out}")
    if args.figures:
        for figure in plot_all(samples, fit, Path(args.figures)):
            print(f"wrote {figure}")
    return 0


def _rerun_path(args: argparse.Namespace, planner_name: str, several: bool) -> Path | None:
    """The .rrd file of one planner's run: FILE itself, or FILE_<planner>.rrd in a compare."""
    if not args.rerun:
        return None
    path = Path(args.rerun)
    return path.with_name(f"{path.stem}_{planner_name}{path.suffix or '.rrd'}") if several else path


def _setup(args: argparse.Namespace):
    """The closed-loop :class:`~experiments.setup.Setup` the run options ask for."""
    from experiments.setup import Setup
    from nearlimit.horizon import HorizonConfig

    return Setup(
        controller=args.controller,
        stitching=not args.no_stitching,
        friction_cap=not args.no_friction_cap,
        stage_speed_bounds=not args.no_stage_speed_bounds,
        stall_escape=not args.no_stall_escape,
        safety_guard=not args.no_safety_guard,
        horizon=HorizonConfig(
            road_bounds=not args.no_road_bounds, swerve_parabolas=not args.no_swerve_parabolas
        ),
        replan_period=args.replan_period,
    )


def _run_one(scenario, planner_name: str, args: argparse.Namespace, rerun_file: Path | None = None):
    """One closed loop with a progress bar; returns (RunResult, RunSummary). With
    ``rerun_file`` every step is logged to that Rerun recording (or spawned to a viewer)."""
    from tqdm import tqdm

    from experiments.comparison import run_planner

    recording = None
    if rerun_file is not None or args.rerun_spawn:
        from rerun_logging.recording import open_recording

        recording = open_recording(
            f"{scenario.name}-{planner_name}",
            scenario.path,
            scenario.obstacles,
            rerun_file,
            spawn=args.rerun_spawn,
            road_half_width=scenario.half_width,
        )
        if recording is None and rerun_file is not None:
            print(
                f"nearlimit: cannot write {rerun_file}; the run goes on without a recording",
                file=sys.stderr,
            )
    observers = [recording.observer] if recording is not None else []
    with tqdm(
        total=round(scenario.path.length),
        unit="m",
        desc=f"{scenario.name} / {planner_name}",
        leave=False,
    ) as bar:

        def progress(s: float) -> None:
            bar.update(max(round(s) - bar.n, 0))

        result, summary = run_planner(
            scenario,
            planner_name,
            args.envelope,
            args.time_limit,
            _setup(args),
            observers,
            progress,
        )
    if recording is not None:
        recording.close()
        if recording.file is not None:
            print(
                f"wrote the Rerun recording {recording.file} (open it with: rerun {recording.file})"
            )
    return result, summary


def _write_trace(result, path: Path) -> None:
    import numpy as np

    np.savetxt(
        path,
        result.trace.array(),
        delimiter=",",
        header=",".join(result.trace.COLUMNS),
        comments="",
        fmt="%.6g",
    )


def _scenario(args: argparse.Namespace):
    """The scenario the options name, with ``--mu`` in place of its own friction if given."""
    from dataclasses import replace

    from experiments.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    return scenario if args.mu is None else replace(scenario, mu=args.mu)


def _cmd_run(args: argparse.Namespace) -> int:
    from experiments.comparison import resolve_envelope
    from experiments.plots import plot_comparison
    from experiments.tables import summary_table
    from limit.lap import limit_lap
    from nearlimit.qss import qss_profile

    scenario = _scenario(args)
    result, summary = _run_one(
        scenario, args.planner, args, _rerun_path(args, args.planner, several=False)
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary.to_dict(), indent=2) + "\n")
    _write_trace(result, out / "trace.csv")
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

    scenario = _scenario(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results, summaries = {}, []
    planners = args.planners or compared_planners()
    for name in planners:
        result, summary = _run_one(
            scenario, name, args, _rerun_path(args, name, several=len(planners) > 1)
        )
        results[name] = result
        summaries.append(summary)
        (out / f"summary_{name}.json").write_text(json.dumps(summary.to_dict(), indent=2) + "\n")
        _write_trace(result, out / f"trace_{name}.csv")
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


def _cmd_limit(args: argparse.Namespace) -> int:
    """``nearlimit limit ggv`` (the car's g-g-v diagram) or ``nearlimit limit SCENARIO``."""
    if args.target == "ggv":
        return _limit_ggv(args)
    from experiments.comparison import resolve_envelope
    from limit.ggv import GGVDiagram
    from limit.lap import ggv_for, limit_lap
    from nearlimit.qss import qss_profile

    args.scenario = args.target
    scenario = _scenario(args)
    ggv = GGVDiagram.load(args.ggv) if args.ggv else ggv_for(scenario.mu)
    lap = limit_lap(scenario.path, scenario.mu, scenario.start_speed, ggv)
    qss = qss_profile(
        scenario.path, resolve_envelope(args.envelope).scaled(scenario.mu), scenario.start_speed
    )
    print(
        f"{scenario.name}: limit lap {lap.lap_time:.2f} s on the car's g-g-v (quasi-steady), "
        f"QSS lap under the planners' envelope {qss.lap_time:.2f} s "
        f"({qss.lap_time / lap.lap_time:.3f}x), top speed {lap.profile.speed.max():.1f} m/s"
        + (" (the diagram's top speed)" if lap.top_speed_reached else "")
    )
    offline = _offline_limit(scenario, ggv) if scenario.obstacles else None
    if args.json:
        report = {
            "scenario": scenario.name,
            "mu": scenario.mu,
            "start_speed": scenario.start_speed,
            "limit_lap_time_s": lap.lap_time,
            "qss_lap_time_s": qss.lap_time,
            "ggv_fingerprint": lap.ggv_fingerprint,
            "top_speed_reached": lap.top_speed_reached,
            "s": lap.profile.s.tolist(),
            "speed": lap.profile.speed.tolist(),
            "offline": None if offline is None else _offline_report(offline),
        }
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")
        print(f"wrote {args.json}")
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


def _offline_limit(scenario, ggv):
    """The obstacle-aware minimum time of ``scenario`` on ``ggv``, printed."""
    from experiments.comparison import scenario_offline_lap

    offline = scenario_offline_lap(scenario, ggv)
    if offline.trajectory is None:
        print(f"{scenario.name}: no obstacle-aware trajectory: {offline.message}")
        return offline
    sides = " ".join("L" if side > 0 else "R" for side in offline.trajectory.sides)
    print(
        f"{scenario.name}: obstacle-aware minimum time {offline.lap_time:.2f} s "
        f"(road half width {scenario.half_width:g} m, {len(scenario.obstacles)} obstacles "
        f"passed {sides}; footprint {offline.min_clearance_m:.2f} m from the nearest, "
        f"{offline.max_footprint_offset_m:.2f} m from the path at most), "
        f"{offline.lap_time / offline.clear.lap_time:.3f}x the clear path's limit lap; "
        f"best of {offline.starts} starts, solved in {offline.solve_time_s:.0f} s"
    )
    return offline


def _offline_report(offline) -> dict:
    """The ``offline`` object of ``nearlimit limit SCENARIO --json`` (docs/design.md)."""
    trajectory = offline.trajectory
    report = {
        "min_time_s": offline.lap_time,
        "message": offline.message,
        "starts": offline.starts,
        "solve_time_s": offline.solve_time_s,
        "min_clearance_m": offline.min_clearance_m if trajectory is not None else None,
        "max_footprint_offset_m": (
            offline.max_footprint_offset_m if trajectory is not None else None
        ),
    }
    if trajectory is not None:
        report |= {
            "sides": list(trajectory.sides),
            "s": trajectory.s.tolist(),
            "t": trajectory.time.tolist(),
            "x": trajectory.xy[:, 0].tolist(),
            "y": trajectory.xy[:, 1].tolist(),
            "lateral": trajectory.lateral.tolist(),
            "speed": trajectory.speed.tolist(),
        }
    return report


def _limit_ggv(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from experiments.comparison import resolve_envelope
    from experiments.limit_figures import comparison_rows, plot_ggv_beside_envelope
    from limit.compute import DEFAULT_SPEEDS, compute_ggv

    mu = 1.0 if args.mu is None else args.mu
    with tqdm(total=len(DEFAULT_SPEEDS), unit="speed", desc="g-g-v of the plant") as bar:
        ggv = compute_ggv(mu=mu, progress=bar.update)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    ggv.save(out)
    envelope = resolve_envelope(args.envelope).scaled(mu)
    print(
        f"{'v m/s':>6}{'lat car':>9}{'lat env':>9}{'acc car':>9}{'acc env':>9}"
        f"{'brk car':>9}{'brk env':>9}{'covered':>9}{'outside':>9}"
    )
    for r in comparison_rows(ggv, envelope):
        print(
            f"{r['speed']:6.0f}{r['car_lateral']:9.2f}{r['envelope_lateral']:9.2f}"
            f"{r['car_accel']:9.2f}{r['envelope_accel']:9.2f}{r['car_brake']:9.2f}"
            f"{r['envelope_brake']:9.2f}{r['covered']:9.1%}{r['outside']:9.1%}"
        )
    print(f"wrote {out}")
    if args.figures:
        directory = Path(args.figures)
        directory.mkdir(parents=True, exist_ok=True)
        figure = plot_ggv_beside_envelope(ggv, envelope, directory / "ggv_vs_envelope.png")
        print(f"wrote {figure}")
    return 0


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


def _seeds(text: str) -> list[int]:
    """Seeds as "1-50", "3" or "1,4,9"."""
    from experiments.sweep_file import parse_seeds

    try:
        return parse_seeds(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _cmd_scenario_evaluate(args: argparse.Namespace) -> int:
    from experiments.random_eval import evaluation_sweep, planner_table, result_of, runs_table
    from experiments.sweep import RESULTS, cell_tasks, latest_rows, read_rows, row_key

    moving = {"no": [False], "yes": [True], "both": [False, True]}[args.moving]
    tasks = cell_tasks(evaluation_sweep(args.seeds, moving, args.mu, args.planners))
    out = Path(args.out)
    print(f"{len(tasks)} runs")
    status = _run_sweep_cells(tasks, out, args)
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


def _run_sweep_cells(tasks, out: Path, args: argparse.Namespace) -> int:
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


def _cmd_sweep(args: argparse.Namespace) -> int:
    if args.sweep_file == "report":
        return _cmd_sweep_report(args)
    from experiments.sweep import cell_tasks
    from experiments.sweep_file import load_sweep

    if args.directory is not None or args.out is None:
        args.sweep_parser.error("run a sweep as: nearlimit sweep SWEEP.toml --out DIR")
    tasks = cell_tasks(load_sweep(args.sweep_file))
    status = _run_sweep_cells(tasks, Path(args.out), args)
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


def _friction(text: str) -> float:
    """A road friction in (0, 2], as a scenario's own mu."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not 0 < value <= 2.0:
        raise argparse.ArgumentTypeError(f"must be a road friction in (0, 2], got {value}")
    return value


def _replan_period(text: str) -> float:
    """A replanning period in s, as the closed loop accepts it (a positive whole number of
    controller periods)."""
    from closed_loop.runner import RunConfig

    try:
        value = float(text)
        RunConfig(replan_period=value)
    except ValueError as err:
        raise argparse.ArgumentTypeError(
            str(err) if "period" in str(err) else f"must be a number, got {text!r}"
        ) from None
    return value


def _whole_number(text: str, minimum: int) -> int:
    """``text`` as a whole number >= ``minimum``, else argparse's error naming the value."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {value}")
    return value


def _workers(text: str) -> int:
    """A number of worker processes, >= 1."""
    return _whole_number(text, 1)


def _seed(text: str) -> int:
    """A random seed, >= 0."""
    return _whole_number(text, 0)


def _add_run_options(parser: argparse.ArgumentParser) -> None:
    from controllers.by_name import CONTROLLERS, DEFAULT_CONTROLLER
    from experiments.scenario import BUILTIN
    from nearlimit.envelope import ENVELOPE_PRESETS

    parser.add_argument(
        "scenario",
        help=f"built-in scenario ({', '.join(BUILTIN)}), a scenario TOML file or a CommonRoad "
        "XML file (.xml, the commonroad extra; its friction is --mu, default 1)",
    )
    parser.add_argument(
        "--envelope",
        default=ENVELOPE_PRESETS[0],
        help=f"acceleration envelope: a preset ({', '.join(ENVELOPE_PRESETS)}) or an envelope "
        "JSON file (as `nearlimit envelope identify` writes)",
    )
    parser.add_argument(
        "--mu",
        type=_friction,
        default=None,
        help="road friction, in place of the scenario's own (the envelope is scaled to it)",
    )
    parser.add_argument(
        "--time-limit", type=float, default=None, help="s (default: the scenario's, else 120)"
    )
    parser.add_argument(
        "--replan-period",
        type=_replan_period,
        default=0.1,
        help="s between replannings (default 0.1, the paper's; a multiple of the 10 ms "
        "controller period)",
    )
    parser.add_argument(
        "--rerun",
        metavar="FILE.rrd",
        help="log every step to a Rerun recording (compare: FILE_<planner>.rrd)",
    )
    parser.add_argument(
        "--rerun-spawn",
        action="store_true",
        help="also stream to a Rerun viewer when one is installed",
    )
    parser.add_argument(
        "--no-stitching",
        action="store_true",
        help="plan from the measured state (the paper's literal Algorithm 1)",
    )
    parser.add_argument(
        "--controller",
        choices=list(CONTROLLERS),
        default=DEFAULT_CONTROLLER,
        help=f"low-level controller (default {DEFAULT_CONTROLLER}): stanley (geometric tracking) "
        "or paper (look-ahead PID)",
    )
    parser.add_argument(
        "--no-friction-cap",
        action="store_true",
        help="let the speed loop command accelerations beyond the friction circle (the paper)",
    )
    parser.add_argument(
        "--no-stage-speed-bounds",
        action="store_true",
        help="MPC planners: the paper's one v_max for the whole horizon, not one per stage",
    )
    parser.add_argument(
        "--no-stall-escape",
        action="store_true",
        help="MPC planners: no second, obstacle-free guess when a plan stops for an obstacle",
    )
    parser.add_argument(
        "--no-safety-guard",
        action="store_true",
        help="MPC planners: drive plans without checking them first (the paper)",
    )
    parser.add_argument(
        "--no-road-bounds",
        action="store_true",
        help="MPC planners: no road-edge constraint (the paper; the run still ends off the road)",
    )
    parser.add_argument(
        "--no-swerve-parabolas",
        action="store_true",
        help="MPC planners: obstacle parabolas as placed, not opened to the car's speed (the paper)",
    )


def _add_cluster_options(parser: argparse.ArgumentParser, default_workers: int | None) -> None:
    """Where a sweep's cells run (``sweep`` and ``scenario evaluate``)."""
    parser.add_argument(
        "--workers",
        type=_workers,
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


def build_parser() -> argparse.ArgumentParser:
    from experiments.planners import AVAILABLE

    parser = argparse.ArgumentParser(prog="nearlimit", description=__doc__)
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run one planner in closed loop on a scenario")
    _add_run_options(run)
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
    _add_run_options(compare)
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

    ablation = sub.add_parser(
        "ablation",
        help="from the paper's algorithm to our defaults, one change at a time (README)",
    )
    ablation.add_argument("--planners", nargs="+", default=["nlp", "scp"], help="planner names")
    ablation.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    ablation.add_argument("--out", default="out/ablation", help="directory for the table")
    ablation.set_defaults(func=_cmd_ablation)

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

    envelope = sub.add_parser("envelope", help="acceleration envelope of the double integrator")
    envelope_sub = envelope.add_subparsers(dest="envelope_command", required=True)
    identify = envelope_sub.add_parser(
        "identify", help="identify the envelope by random sampling of the plant"
    )
    identify.add_argument(
        "--samples",
        type=int,
        default=20000,
        help="total samples, split over 8 speeds (default 20000)",
    )
    identify.add_argument(
        "--seed", type=int, default=0, help="random seed (the result is deterministic for a seed)"
    )
    identify.add_argument("--mu", type=float, default=1.0, help="road friction to identify at")
    identify.add_argument(
        "--workers", type=int, default=None, help="processes (default: all cores)"
    )
    identify.add_argument("--out", default="out/envelope.json", help="envelope file to write")
    identify.add_argument(
        "--figures", default="out/envelope", help="directory for the figures (empty: none)"
    )
    identify.set_defaults(func=_cmd_envelope_identify)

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
    _add_cluster_options(sweep, default_workers=None)
    sweep.set_defaults(func=_cmd_sweep, sweep_parser=sweep)

    limit = sub.add_parser(
        "limit",
        help="the car's true limit: `limit ggv` (the plant's g-g-v diagram) or `limit SCENARIO` "
        "(the minimum lap time on it; with obstacles also the obstacle-aware minimum time)",
    )
    limit.add_argument(
        "target", help="ggv, or a built-in scenario or scenario TOML file for its limit lap"
    )
    limit.add_argument(
        "--mu", type=_friction, default=None, help="road friction (default: the scenario's; 1)"
    )
    limit.add_argument(
        "--envelope", default="identified", help="envelope compared with (a preset or a file)"
    )
    limit.add_argument("--ggv", metavar="FILE", help="SCENARIO: a g-g-v file (`limit ggv --out`)")
    limit.add_argument("--json", metavar="FILE", help="SCENARIO: write the limit lap as JSON")
    limit.add_argument("--out", default="out/ggv.json", help="ggv: the g-g-v file to write")
    limit.add_argument(
        "--figures", default="out/ggv", help="ggv: directory for the figure (empty: none)"
    )
    limit.set_defaults(func=_cmd_limit)

    scenario = sub.add_parser("scenario", help="scenario files")
    scenario_sub = scenario.add_subparsers(dest="scenario_command", required=True)
    evaluate = scenario_sub.add_parser(
        "evaluate",
        help="run planners on random scenarios (seeds x moving x mu x planner) and count clean runs",
    )
    evaluate.add_argument("seeds", type=_seeds, help="seeds, e.g. 1-50 or 1,4,9")
    evaluate.add_argument(
        "--moving", choices=("no", "yes", "both"), default="both", help="moving obstacles"
    )
    evaluate.add_argument("--mu", type=_friction, nargs="+", default=[1.0], help="road frictions")
    evaluate.add_argument(
        "--planners",
        nargs="+",
        choices=list(AVAILABLE),
        default=["nlp", "scp", "kinematic"],
        help="planner names",
    )
    _add_cluster_options(evaluate, default_workers=2)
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
        "--seed", type=_seed, required=True, help="random seed (the same seed, the same file)"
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
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    from controllers.by_name import UnknownControllerError
    from experiments.planners import UnknownPlannerError
    from experiments.scenario import ScenarioError
    from experiments.sweep_file import SweepError
    from limit.ggv import GGVError
    from nearlimit.envelope import EnvelopeError

    try:
        return int(args.func(args) or 0)
    except (
        ScenarioError,
        UnknownPlannerError,
        UnknownControllerError,
        EnvelopeError,
        SweepError,
        GGVError,
    ) as err:
        print(f"nearlimit: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
