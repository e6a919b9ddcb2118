"""The options of a closed-loop run (``nearlimit run`` and ``compare``) and what they name:
the scenario and the closed loop's :class:`~experiments.setup.Setup`."""

from __future__ import annotations

import argparse

from experiments.cli import options


def scenario_from(args: argparse.Namespace):
    """The scenario the options name, with ``--mu`` in place of its own friction if given."""
    from dataclasses import replace

    from experiments.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    return scenario if args.mu is None else replace(scenario, mu=args.mu)


def setup_from(args: argparse.Namespace):
    """The closed-loop :class:`~experiments.setup.Setup` the run options ask for."""
    from experiments.setup import Setup
    from nearlimit.horizon import HorizonConfig

    return Setup(
        controller=args.controller,
        stitching=not args.no_stitching,
        friction_cap=not args.no_friction_cap,
        driven_axle_cap=not args.no_driven_axle_cap,
        stage_speed_bounds=not args.no_stage_speed_bounds,
        stall_escape=not args.no_stall_escape,
        safety_guard=not args.no_safety_guard,
        point_mass=not args.no_point_mass,
        horizon=HorizonConfig(
            road_bounds=not args.no_road_bounds,
            swerve_parabolas=not args.no_swerve_parabolas,
            shared_sides=not args.no_shared_sides,
            drop_passed=not args.keep_passed_obstacles,
            passing_line=not args.no_passing_line,
            swerve_moves=not args.swerve_zones_from_path,
        ),
        replan_period=args.replan_period,
        latency=args.latency,
    )


def add_run_options(parser: argparse.ArgumentParser) -> None:
    """The scenario and the options of the closed loop, as ``run`` and ``compare`` take them."""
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
        type=options.friction,
        default=None,
        help="road friction, in place of the scenario's own (the envelope is scaled to it)",
    )
    parser.add_argument(
        "--time-limit", type=float, default=None, help="s (default: the scenario's, else 120)"
    )
    parser.add_argument(
        "--replan-period",
        type=options.replan_period,
        default=0.1,
        help="s between replannings (default 0.1, the paper's; a multiple of the 10 ms "
        "controller period)",
    )
    parser.add_argument(
        "--latency",
        metavar="SECONDS|measured",
        type=options.latency,
        default=0.0,
        help="s from each request to its plan taking over while the car drives on (default 0: "
        "the simulation pauses while the planner solves, as the paper's), or 'measured': "
        "each solve's own wall time",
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
        "--no-driven-axle-cap",
        action="store_true",
        help="let the speed loop command drive beyond the rear (driven) axle's own friction "
        "circle (docs/design.md pitfall 48; the paper)",
    )
    parser.add_argument(
        "--no-stage-speed-bounds",
        action="store_true",
        help="MPC planners: the paper's one v_max for the whole horizon, not one per stage",
    )
    parser.add_argument(
        "--no-point-mass",
        action="store_true",
        help="nlp and scp: plan with the paper's double integrator, eq. (7), whose body turns "
        "for free (docs/design.md, pitfall 29), not with the point mass in its velocity frame",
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
    parser.add_argument(
        "--no-shared-sides",
        action="store_true",
        help="MPC planners: each obstacle on the side its own offset gives, even side by side with another (the paper)",
    )
    parser.add_argument(
        "--keep-passed-obstacles",
        action="store_true",
        help="MPC planners: keep seeing obstacles the car has left behind (the paper)",
    )
    parser.add_argument(
        "--no-passing-line",
        action="store_true",
        help="MPC planners: eq. (13) pulls every stage toward the path, also beside an "
        "obstacle (docs/design.md pitfall 49; the paper)",
    )
    parser.add_argument(
        "--swerve-zones-from-path",
        action="store_true",
        help="MPC planners: every obstacle's swerve zone sized for a car on the path, also "
        "when the car is beside it already (docs/design.md pitfall 50)",
    )
