"""``nearlimit limit``: the car's true limit, ``limit ggv`` (the plant's g-g-v diagram beside
the planners' envelope) or ``limit SCENARIO`` (the minimum lap time on it; with obstacles also
the obstacle-aware minimum time)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from experiments.cli import options
from experiments.cli.run_options import scenario_from


def _cmd_limit(args: argparse.Namespace) -> int:
    """``nearlimit limit ggv`` (the car's g-g-v diagram) or ``nearlimit limit SCENARIO``."""
    if args.target == "ggv":
        return _limit_ggv(args)
    from experiments.comparison import resolve_envelope
    from limit.ggv import GGVDiagram
    from limit.lap import ggv_for, limit_lap
    from nearlimit.qss import qss_profile

    args.scenario = args.target
    scenario = scenario_from(args)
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


def add_commands(sub: argparse._SubParsersAction) -> None:
    """``limit`` with its options."""
    limit = sub.add_parser(
        "limit",
        help="the car's true limit: `limit ggv` (the plant's g-g-v diagram) or `limit SCENARIO` "
        "(the minimum lap time on it; with obstacles also the obstacle-aware minimum time)",
    )
    limit.add_argument(
        "target", help="ggv, or a built-in scenario or scenario TOML file for its limit lap"
    )
    limit.add_argument(
        "--mu",
        type=options.friction,
        default=None,
        help="road friction (default: the scenario's; 1)",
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
