"""Comparing planners on one scenario, as a library: what the CLI and the notebooks call."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from closed_loop.car import car_geometry
from closed_loop.runner import RunConfig, RunResult, run_closed_loop
from closed_loop.summary import RunSummary, summarize
from controllers.by_name import make_controller
from experiments.planners import make_planner
from experiments.scenario import Scenario
from experiments.setup import Setup
from limit.ggv import GGVDiagram
from limit.lap import LimitLap, ggv_for, limit_lap
from limit.offline import OfflineLap, OfflineProblem, offline_lap
from nearlimit.envelope import AccelerationEnvelope, load_envelope
from nearlimit.planning import Planner
from nearlimit.qss import SpeedProfile, qss_profile
from sim.vehicle import VehicleParams


@dataclass(frozen=True)
class Comparison:
    """Runs of several planners on one scenario, with the QSS profile under the planners'
    envelope and the car's limit lap they are measured against."""

    scenario: Scenario
    results: dict[str, RunResult]
    summaries: list[RunSummary]
    qss: SpeedProfile
    lateral_accel: float  # m/s^2, the envelope's beta at the scenario's mu
    limit: LimitLap  # the car's limit lap (limit.lap)
    offline: OfflineLap | None  # the obstacle-aware minimum time (limit.offline); None
    # without obstacles


EnvelopeChoice = str | Path | AccelerationEnvelope  # a preset name, an envelope file, or one


def resolve_envelope(envelope: EnvelopeChoice) -> AccelerationEnvelope:
    """The envelope a preset name or file stands for (:func:`nearlimit.envelope.load_envelope`)."""
    return envelope if isinstance(envelope, AccelerationEnvelope) else load_envelope(envelope)


def run_planner(
    scenario: Scenario,
    name: str,
    envelope: EnvelopeChoice = "identified",
    time_limit: float | None = None,
    setup: Setup | None = None,
    observers=(),
    progress=None,
    bare: Planner | None = None,
) -> tuple[RunResult, RunSummary]:
    """One planner in closed loop on ``scenario`` under ``setup`` (default: ours): the run
    and its summary. ``bare``: an MPC built before for this planner, envelope and setup
    (:func:`experiments.planners.make_bare_planner`), reused instead of building one."""
    setup = setup or Setup()
    env = resolve_envelope(envelope)
    config = RunConfig(
        time_limit=time_limit or scenario.duration or 120.0,
        replan_period=setup.replan_period,
        latency=setup.latency,
        stitching=setup.stitching,
        horizon=setup.horizon,
    )
    vehicle = VehicleParams()
    planner = make_planner(
        name,
        env,
        setup.horizon,
        scenario,
        setup.stage_speed_bounds,
        setup.stall_escape,
        car_geometry(vehicle),
        setup.safety_guard,
        bare,
        setup.point_mass,
    )
    controller = make_controller(
        setup.controller,
        vehicle,
        scenario.mu,
        config.control_period,
        setup.friction_cap,
        setup.driven_axle_cap,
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
        half_width=scenario.half_width,
    )
    summary = summarize(
        result,
        scenario.name,
        name,
        env,
        scenario.mu,
        scenario.start_speed,
        vehicle,
        limit_lap_time=limit_lap_time(scenario),
    )
    return result, summary


def compare_planners(
    scenario: Scenario,
    planners: list[str],
    envelope: EnvelopeChoice = "identified",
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
    scaled = resolve_envelope(envelope).scaled(scenario.mu)
    return Comparison(
        scenario,
        results,
        summaries,
        qss_profile(scenario.path, scaled, scenario.start_speed),
        scaled.beta,
        limit_lap(scenario.path, scenario.mu, scenario.start_speed),
        scenario_offline_lap(scenario) if scenario.obstacles else None,
    )


def scenario_offline_lap(scenario: Scenario, ggv: GGVDiagram | None = None) -> OfflineLap:
    """The obstacle-aware minimum time of ``scenario`` for the default car on ``ggv`` (default:
    the car's diagram at the scenario's mu; :func:`limit.offline.offline_lap`, cached)."""
    problem = OfflineProblem(
        scenario.path,
        scenario.mu,
        scenario.start_speed,
        scenario.half_width,
        scenario.obstacles,
        car_geometry(VehicleParams()),
        ggv or ggv_for(scenario.mu),
    )
    return offline_lap(problem)


def limit_lap_time(scenario: Scenario) -> float:
    """The run summary's ``limit_lap_time_s``, s: the clear path's limit lap, obstacles or
    not. The obstacle-aware minimum time (:func:`scenario_offline_lap`) takes about two
    minutes per scenario on a cold cache: ``nearlimit compare`` and ``nearlimit limit`` report
    it once per scenario, not every run (a sweep of random scenarios, the tests)."""
    return limit_lap(scenario.path, scenario.mu, scenario.start_speed).lap_time
