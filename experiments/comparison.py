"""Comparing planners on one scenario, as a library: what the CLI and the notebooks call."""

from __future__ import annotations

from dataclasses import dataclass, field

from experiments.planners import CONTROLLERS, make_controller, make_planner
from experiments.scenario import Scenario
from nearlimit.envelope import envelope_preset
from nearlimit.horizon import HorizonConfig
from nearlimit.qss import SpeedProfile, qss_profile
from sim.metrics import RunSummary, summarize
from sim.runner import RunConfig, RunResult, run_closed_loop
from sim.vehicle import VehicleParams


@dataclass(frozen=True)
class Comparison:
    """Runs of several planners on one scenario, with the QSS limit they are measured against."""

    scenario: Scenario
    results: dict[str, RunResult]
    summaries: list[RunSummary]
    qss: SpeedProfile
    lateral_accel: float  # m/s^2, the envelope's beta at the scenario's mu


@dataclass(frozen=True)
class Setup:
    """How the closed loop around a planner is set up. Each field is one departure from the
    paper (README "Ablation"); the defaults are ours, :func:`paper_setup` is the paper's."""

    controller: str = CONTROLLERS[0]  # low-level controller: stanley or paper
    stitching: bool = True  # DESIGN.md pitfall 1
    friction_cap: bool = True  # DESIGN.md pitfall 2, in the speed loop
    stage_speed_bounds: bool = True  # DESIGN.md pitfall 4, in planner_nlp and planner_convex
    stall_escape: bool = True  # nearlimit.escape: a second guess when a plan stops for an obstacle
    horizon: HorizonConfig = field(default_factory=HorizonConfig)  # pitfalls 3 and 5


def paper_setup() -> Setup:
    """Algorithm 1 and section V as the paper reads: a quintic fit on [s0, s0 + v0 T],
    kappa_max and v_max = sqrt(mu g / kappa_max) from the fit, plans from the measured state,
    the look-ahead PID without a friction cap."""
    return Setup(
        controller="paper",
        stitching=False,
        friction_cap=False,
        stage_speed_bounds=False,
        stall_escape=False,
        horizon=HorizonConfig(
            reference="poly", window="paper", kappa_source="fit", lateral_limit="paper"
        ),
    )


def run_planner(
    scenario: Scenario,
    name: str,
    envelope: str = "identified",
    time_limit: float | None = None,
    setup: Setup | None = None,
    observers=(),
    progress=None,
) -> tuple[RunResult, RunSummary]:
    """One planner in closed loop on ``scenario`` under ``setup`` (default: ours): the run
    and its summary."""
    setup = setup or Setup()
    env = envelope_preset(envelope)
    config = RunConfig(
        time_limit=time_limit or scenario.duration or 120.0,
        stitching=setup.stitching,
        horizon=setup.horizon,
    )
    planner = make_planner(
        name, env, setup.horizon, scenario, setup.stage_speed_bounds, setup.stall_escape
    )
    vehicle = VehicleParams()
    controller = make_controller(
        setup.controller, vehicle, scenario.mu, config.control_period, setup.friction_cap
    )
    result = run_closed_loop(
        planner,
        scenario.path,
        env,
        scenario.mu,
        scenario.start_speed,
        scenario.obstacles,
        vehicle=vehicle,
        controller=controller,
        config=config,
        observers=observers,
        progress=progress,
    )
    return result, summarize(result, scenario.name, name, env, scenario.mu, scenario.start_speed)


def compare_planners(
    scenario: Scenario,
    planners: list[str],
    envelope: str = "identified",
    time_limit: float | None = None,
    setup: Setup | None = None,
    observers_for=None,
) -> Comparison:
    """Run each planner in closed loop on ``scenario`` (``observers_for(name)`` may give observers)."""
    results, summaries = {}, []
    for name in planners:
        observers = observers_for(name) if observers_for else ()
        results[name], summary = run_planner(scenario, name, envelope, time_limit, setup, observers)
        summaries.append(summary)
    scaled = envelope_preset(envelope).scaled(scenario.mu)
    return Comparison(
        scenario,
        results,
        summaries,
        qss_profile(scenario.path, scaled, scenario.start_speed),
        scaled.beta,
    )


def summary_table(summaries: list[RunSummary]) -> str:
    """The comparison table (the paper's Table II and more) as fixed-width text."""
    header = f"{'planner':<20}{'end':>10}{'lap s':>8}{'/QSS':>7}{'mean v':>8}{'lat RMS':>9}{'lat max':>9}{'clear m':>9}{'coll':>6}{'fail':>6}{'med ms':>8}{'p95 ms':>8}{'slip deg':>9}"
    rows = [header]
    for s in summaries:
        ratio = (
            f"{s.lap_time_ratio_to_qss:7.2f}"
            if s.lap_time_ratio_to_qss is not None
            else f"{'-':>7}"
        )
        clear = (
            f"{s.min_obstacle_clearance_m:9.2f}"
            if s.min_obstacle_clearance_m is not None
            else f"{'-':>9}"
        )
        rows.append(
            f"{s.planner:<20}{s.end_reason:>10}{s.sim_time_s:8.1f}{ratio}{s.mean_speed_mps:8.2f}{s.lateral_error_rms_m:9.3f}{s.lateral_error_max_m:9.3f}"
            f"{clear}{s.collisions:6d}{s.plan_failures:6d}{s.solve_time_ms['median']:8.2f}{s.solve_time_ms['p95']:8.2f}{s.max_sideslip_deg:9.1f}"
        )
    return "\n".join(rows)
