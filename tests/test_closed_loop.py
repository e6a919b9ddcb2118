"""Low-level control, the QSS limit and short closed loops through the command line."""

import itertools
import json
from dataclasses import replace

import numpy as np
import pytest

from closed_loop.runner import RunConfig, run_closed_loop
from closed_loop.summary import summarize
from controllers.paper_pid import PaperController
from controllers.stanley import StanleyController
from experiments.cli import main
from experiments.scenario import load_scenario
from nearlimit.envelope import AccelerationEnvelope, identified_envelope
from nearlimit.fallback import braking_plan
from nearlimit.path import Arc, ReferencePath, Straight
from nearlimit.planning import Plan
from nearlimit.qss import qss_profile
from sim.plant import Plant, S
from sim.vehicle import VehicleParams

ENV = identified_envelope()
SUMMARY_FIELDS = {
    "scenario", "planner", "finished", "sim_time_s", "distance_m", "mean_speed_mps", "max_speed_mps",
    "lateral_error_rms_m", "lateral_error_max_m", "min_obstacle_clearance_m", "collisions", "plans",
    "plan_failures", "solve_time_ms", "wall_time_s", "qss_lap_time_s", "lap_time_ratio_to_qss", "end_reason",
}  # fmt: skip

CURVE = """
name = "short-curve"
start_speed = 10.0
[[segment]]
kind = "straight"
length = 20.0
[[segment]]
kind = "arc"
radius = 20.0
angle_deg = 90.0
[[segment]]
kind = "straight"
length = 40.0
"""
OBSTACLE = """
name = "short-obstacle"
start_speed = 10.0
[[segment]]
kind = "straight"
length = 140.0
[[obstacle]]
s = 60.0
offset = 0.0
radius = 0.8
"""


def _straight_plan(speed: float, y: float, t0: float, duration: float = 30.0) -> Plan:
    t = np.linspace(t0, t0 + duration, 151)
    x = speed * (t - t0)
    return Plan(
        t=t, xy=np.column_stack([x, np.full_like(x, y)]), heading=np.zeros_like(t), speed=np.full_like(t, speed),
        accel=np.zeros(150), sigma=x, states=np.zeros((151, 0)), controls=np.zeros((150, 0)),
        model="path", success=True, status="test",
    )  # fmt: skip


@pytest.mark.parametrize("controller", [PaperController, StanleyController])
def test_controller_tracks_a_constant_speed_straight_and_limits_steering_rate(controller):
    vehicle = VehicleParams()
    plant = Plant(vehicle)
    control = controller(vehicle)
    plan = _straight_plan(15.0, 1.0, 0.0)  # 1 m to the left of the car's start
    state = plant.rolling_state(14.0)
    steers = []
    for k in range(1500):
        out = control.step(state, plan, k * 0.01)
        steers.append(out.inputs[-1])
        state = plant.step(state, out.inputs, 10)
    assert state[S.Y] == pytest.approx(1.0, abs=0.05)
    assert state[S.VX] == pytest.approx(15.0, abs=0.1)
    assert np.max(np.abs(np.diff(steers))) <= vehicle.max_steer_rate * 0.01 + 1e-12
    assert np.max(np.abs(steers)) <= vehicle.max_steer


def test_run_options_reach_the_closed_loop_setup():
    from experiments.cli import build_parser
    from experiments.cli.run_options import setup_from
    from experiments.setup import Setup
    from nearlimit.horizon import HorizonConfig

    parse = build_parser().parse_args
    assert setup_from(parse(["run", "paper-lap"])) == Setup()
    flags = ["--controller", "paper", "--no-stitching", "--no-friction-cap", "--no-driven-axle-cap"]
    flags += ["--no-stage-speed-bounds", "--no-stall-escape", "--no-passing-line"]
    flags += ["--swerve-zones-from-path"]
    paper = setup_from(parse(["run", "paper-lap", *flags]))
    assert paper == Setup(
        controller="paper",
        stitching=False,
        friction_cap=False,
        driven_axle_cap=False,
        stage_speed_bounds=False,
        stall_escape=False,
        horizon=HorizonConfig(passing_line=False, swerve_moves=False),
    )


def test_ablation_goes_from_the_paper_to_the_defaults_one_change_at_a_time():
    from dataclasses import asdict

    from experiments.ablation import ablation_steps
    from experiments.setup import Setup, paper_setup

    steps = [setup for _, setup in ablation_steps()]
    assert steps[0] == paper_setup() and steps[-1] == Setup()

    def flat(setup):
        fields = asdict(setup)
        return {**fields.pop("horizon"), **fields}

    for before, after in itertools.pairwise(steps):
        changed = {k for k, v in flat(after).items() if flat(before)[k] != v}
        assert 1 <= len(changed) <= 2, changed  # the spline reference comes with its window


def _constant_envelope():
    return AccelerationEnvelope(
        alpha=9.0,
        beta=8.0,
        polygon_a=((2.0, 1.0), (2.0, -1.0)),
        polygon_b=(50.0, 50.0),
        a_min_coeffs=(-8.0,),
        a_max_coeffs=(3.0,),
        gamma=0.2,
    )


def test_qss_reaches_sqrt_beta_r_in_a_circle_and_accelerates_as_the_closed_form():
    env = _constant_envelope()
    path = ReferencePath.from_segments([Straight(100.0), Arc(30.0, np.pi), Straight(10.0)])
    profile = qss_profile(path, env, start_speed=5.0, spacing=0.1)
    assert profile.speed_at(100.0 + 30.0 * np.pi / 2) == pytest.approx(
        np.sqrt(8.0 * 30.0), rel=1e-6
    )
    # Until braking starts, v^2 = v0^2 + 2 a_max s on the straight.
    v_circle = np.sqrt(8.0 * 30.0)
    braking_start = 100.0 - (25.0 + 2 * 3.0 * 100.0 - v_circle**2) / (2 * (3.0 + 8.0))
    s = np.linspace(1.0, braking_start - 1.0, 20)
    assert profile.speed_at(s) == pytest.approx(np.sqrt(25.0 + 6.0 * s), rel=1e-3)
    assert profile.speed_at(99.9) == pytest.approx(v_circle, rel=1e-2)


# Tracking tolerances. Lateral RMS and max within 25 % of the expected figure: a run whose
# tracking degrades by half (1.5x) fails, and so does a README figure a quarter out of date.
# Lap / QSS within 0.005 of the expected ratio: the laps below are 3-6 % over QSS, so a lap
# whose excess over QSS grows by half fails too.
TRACKING_REL = 0.25
LAP_RATIO_ABS = 0.005


@pytest.mark.parametrize(
    ("planner", "controller", "rms", "max_error", "lap_ratio"),
    [("nlp", "stanley", 0.044, 0.096, 1.003), ("kinematic", "stanley", 0.049, 0.109, 1.000),
     ("nlp-converged", "stanley", 0.044, 0.096, 1.003), ("scp", "stanley", 0.048, 0.117, 1.003),
     ("nlp", "paper", 0.191, 0.437, 1.009)],
)  # fmt: skip
def test_short_closed_loop_finishes_with_every_summary_field(
    tmp_path, planner, controller, rms, max_error, lap_ratio
):
    """Every planner and steering law through the command line on a short curve. The README
    has no figures for this scenario: the expected tracking figures are this run's, measured
    when the test was written; the lap is measured against the QSS lap computed here from
    nearlimit.qss (6.42 s), not against the summary's own."""
    scenario = tmp_path / "curve.toml"
    scenario.write_text(CURVE)
    out = tmp_path / planner
    command = ["run", str(scenario), "--planner", planner, "--controller", controller]
    assert main([*command, "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) >= SUMMARY_FIELDS
    assert summary["finished"] and summary["end_reason"] == "finished"
    sc = load_scenario(scenario)
    qss_lap = qss_profile(sc.path, ENV.scaled(sc.mu), sc.start_speed).lap_time
    assert summary["qss_lap_time_s"] == pytest.approx(qss_lap, rel=1e-12)
    assert summary["sim_time_s"] / qss_lap == pytest.approx(lap_ratio, abs=LAP_RATIO_ABS)
    assert summary["lateral_error_rms_m"] == pytest.approx(rms, rel=TRACKING_REL)
    assert summary["lateral_error_max_m"] == pytest.approx(max_error, rel=TRACKING_REL)
    assert summary["plan_failures"] == 0
    assert summary["min_obstacle_clearance_m"] is None
    assert (out / "trace.csv").exists() and (out / "trajectories.png").exists()


# README "Closed loop", `nearlimit compare paper-lap` (the ablation table's last rows give
# the lap ratios to three digits; the safety guard changes nothing on the clear lap).
README_PAPER_LAP = {
    "nlp": {"lap_s": 34.5, "lap_ratio": 1.009, "rms": 0.071, "max_error": 0.249},
    "qss-tracker": {"lap_s": 35.9, "lap_ratio": 1.050, "rms": 0.032, "max_error": 0.104},
}
README_QSS_LAP_S = 34.2
README_NLP_OVER_QSS_TRACKER = 0.962
# paper-obstacles, nlp, with the safety guard, the road corridor and the opened parabolas
# (the defaults): the README's `nearlimit compare paper-obstacles` row.
DESIGN_PAPER_OBSTACLES_NLP = {"clearance": 1.03}  # m, docs/design.md pitfall 44
LAP_S_ABS = 0.1  # s: the README's lap times are printed to 0.1 s


@pytest.fixture(scope="module")
def paper_lap_runs():
    from experiments.comparison import run_planner

    scenario = load_scenario("paper-lap")
    qss = qss_profile(scenario.path, ENV.scaled(scenario.mu), scenario.start_speed)
    return qss, {name: run_planner(scenario, name)[1] for name in README_PAPER_LAP}


@pytest.mark.parametrize("planner", sorted(README_PAPER_LAP))
def test_paper_lap_reproduces_the_readme_table(paper_lap_runs, planner):
    """The README's paper-lap rows, with the QSS lap computed here from nearlimit.qss."""
    qss, runs = paper_lap_runs
    summary, expected = runs[planner], README_PAPER_LAP[planner]
    assert qss.lap_time == pytest.approx(README_QSS_LAP_S, abs=0.05)
    assert summary.qss_lap_time_s == pytest.approx(qss.lap_time, rel=1e-12)
    assert summary.end_reason == "finished"
    assert summary.sim_time_s == pytest.approx(expected["lap_s"], abs=LAP_S_ABS)
    assert summary.sim_time_s / qss.lap_time == pytest.approx(
        expected["lap_ratio"], abs=LAP_RATIO_ABS
    )
    assert summary.lateral_error_rms_m == pytest.approx(expected["rms"], rel=TRACKING_REL)
    assert summary.lateral_error_max_m == pytest.approx(expected["max_error"], rel=TRACKING_REL)


def test_paper_lap_nlp_laps_within_the_readme_share_of_the_baseline(paper_lap_runs):
    _, runs = paper_lap_runs
    ratio = runs["nlp"].sim_time_s / runs["qss-tracker"].sim_time_s
    assert ratio == pytest.approx(README_NLP_OVER_QSS_TRACKER, abs=0.002)  # 0.07 s in 35.9 s


def test_paper_obstacles_nlp_keeps_clear_and_drives_only_checked_plans():
    """paper-obstacles with nlp and the safety guard: no collision, no unsafe plan driven and
    the documented 1.03 m clearance (a clearance halved fails: tolerance 0.1 m). Whether the
    run finishes is not asserted: the R = 10 m hairpin is a knife edge where a sub-millimetre
    change of the reference fit or 1e-7 on a weight turns a finish into a road departure
    (docs/design.md, pitfall 27; README "The whole replanning step"); the README's table
    shows the run as measured."""
    from experiments.comparison import run_planner

    scenario = load_scenario("paper-obstacles")
    _, summary = run_planner(scenario, "nlp")
    assert summary.collisions == 0 and summary.unsafe_plans_driven == 0
    assert summary.min_obstacle_clearance_m == pytest.approx(
        DESIGN_PAPER_OBSTACLES_NLP["clearance"], abs=0.1
    )


class AlwaysFails:
    """A planner whose every solve fails: the closed loop must carry on with fallbacks."""

    name = "always-fails"

    def reset(self) -> None:
        pass

    def plan(self, request):
        return replace(braking_plan(request, 3.0, "path", message="test failure"), solve_time_s=0.0)


def test_a_planner_that_always_fails_still_yields_a_complete_run(tmp_path):
    scenario = tmp_path / "curve.toml"
    scenario.write_text(CURVE)
    sc = load_scenario(scenario)
    result = run_closed_loop(
        AlwaysFails(), sc.path, ENV, sc.mu, sc.start_speed, config=RunConfig(time_limit=8.0)
    )
    summary = summarize(result, sc.name, "always-fails", ENV, sc.mu, sc.start_speed)
    # One plan per 0.1 s for 8 s, every one failed.
    assert summary.plans == 80 and summary.plan_failures == summary.plans
    # Braking at 3 m/s^2 from 10 m/s it stands still from about 3.4 s: the stall rule (5 s)
    # would end the run at about 8.4 s, so the 8 s time limit comes first.
    assert summary.end_reason == "time_limit" and summary.sim_time_s == pytest.approx(8.0)
    assert not summary.finished and summary.lap_time_ratio_to_qss is None
    # Its plans brake at 3 m/s^2 along the reference from at most 10 m/s: on the R = 20 m
    # arc at most hypot(3, 10^2 / 20) = 5.83 m/s^2, and at least the braking itself.
    assert 3.0 - 1e-6 <= summary.max_plan_acceleration_mps2 <= np.hypot(3.0, 10.0**2 / 20.0) + 0.05
    assert summary.plans_beyond_grip == 0


def test_a_car_that_stops_ends_the_run_as_stalled(tmp_path):
    """AlwaysFails brakes at 3 m/s^2 from 10 m/s: standing still from about 3.4 s, the run
    ends 5 s later as stalled, not at the 60 s time limit."""
    scenario = tmp_path / "curve.toml"
    scenario.write_text(CURVE)
    sc = load_scenario(scenario)
    result = run_closed_loop(
        AlwaysFails(), sc.path, ENV, sc.mu, sc.start_speed, config=RunConfig(time_limit=60.0)
    )
    assert result.end_reason == "stalled"
    assert 8.0 <= result.sim_time < 9.5
    assert abs(result.trace.column("vx")[-1]) < 0.3


def test_unknown_planner_and_bad_scenario_are_clear_errors(tmp_path, capsys):
    assert main(["run", "paper-lap", "--planner", "nope", "--out", str(tmp_path)]) == 2
    assert "unknown planner 'nope'" in capsys.readouterr().err
    assert main(["run", str(tmp_path / "missing.toml"), "--out", str(tmp_path)]) == 2
    assert "no such scenario file" in capsys.readouterr().err


def test_qss_tracker_reaches_sqrt_beta_r_in_the_circle_and_accelerates_in_closed_form():
    from nearlimit.horizon import prepare_request
    from planner_qss import QssTracker

    env = _constant_envelope()
    path = ReferencePath.from_segments([Straight(150.0), Arc(30.0, np.pi), Straight(20.0)])
    tracker = QssTracker(path, env, factor=1.0)
    # From 5 m/s at the start the plan accelerates at a_max: v^2 = 25 + 2 * 3 * s.
    start = prepare_request([0.0, 0.0, 0.0, 5.0, 0.0, 0.0], path, env, 1.0)
    plan = tracker.plan(start)
    assert plan.speed**2 == pytest.approx(25.0 + 6.0 * plan.sigma, rel=1e-3)
    # In the circle it holds sqrt(beta R).
    xy = path.position(150.0 + 30.0)
    inside = prepare_request(
        [xy[0], xy[1], float(path.heading_at(180.0)), np.sqrt(8.0 * 30.0), 0.0, 0.0],
        path,
        env,
        1.0,
        s_hint=180.0,
    )
    assert tracker.plan(inside).speed[:5] == pytest.approx(
        np.full(5, np.sqrt(8.0 * 30.0)), rel=1e-3
    )
    scaled = QssTracker(path, env, factor=0.95).plan(inside)
    assert scaled.speed[-1] == pytest.approx(0.95 * np.sqrt(8.0 * 30.0), rel=1e-2)


def test_qss_tracker_says_it_ignores_obstacles(tmp_path):
    scenario = tmp_path / "obstacle.toml"
    scenario.write_text(OBSTACLE)
    out = tmp_path / "run"
    assert main(["run", str(scenario), "--planner", "qss-tracker", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["finished"] and summary["collisions"] == 1  # counted, not hidden
