"""The command line's options: envelope files, --mu, the help, errors for people."""

from __future__ import annotations

import json

import numpy as np
import pytest
from envelope_margins import radius_by_margins

from experiments.cli import build_parser, main
from experiments.planners import AVAILABLE
from experiments.scenario import BUILTIN, load_scenario
from identification.braking import DIRECTIONS
from limit.lap import ggv_for
from nearlimit.envelope import AccelerationEnvelope
from nearlimit.qss import qss_profile


@pytest.fixture(scope="module")
def identified_file(tmp_path_factory):
    """An envelope written by `nearlimit envelope identify` (few samples: seconds)."""
    out = tmp_path_factory.mktemp("envelope") / "envelope.json"
    args = ["envelope", "identify", "--samples", "400", "--seed", "3", "--workers", "1"]
    assert main([*args, "--mu", "0.8", "--out", str(out), "--figures", ""]) == 0
    return out


def test_run_takes_the_envelope_file_identify_writes_and_the_mu_flag(identified_file, tmp_path):
    out = tmp_path / "run"
    args = ["run", "paper-lap", "--envelope", str(identified_file), "--mu", "0.8"]
    assert main([*args, "--planner", "qss-tracker", "--time-limit", "2", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    # The QSS lap in the summary is the one of that file's envelope at mu = 0.8, computed here
    # independently; the packaged envelope or the scenario's mu = 1 would give another.
    envelope = AccelerationEnvelope.load(identified_file)
    assert envelope.mu_ref == 0.8
    path = load_scenario("paper-lap").path
    expected = qss_profile(path, envelope.scaled(0.8), summary_start_speed(path)).lap_time
    assert summary["qss_lap_time_s"] == pytest.approx(expected, rel=1e-9)
    at_mu_1 = qss_profile(path, envelope.scaled(1.0), summary_start_speed(path)).lap_time
    assert abs(at_mu_1 - expected) > 0.5


def test_identify_keeps_braking_inside_the_cars_ggv_at_its_mu(identified_file):
    """identify fits the braking rows on the car's g-g-v at the file's mu (0.8): its braking
    half is inside that diagram (on the planners' own margins) at the fit's speeds. (400
    samples reach less far than the car: this small fit is inside already, and says so.)"""
    envelope = AccelerationEnvelope.load(identified_file)
    added = envelope.metadata["braking_rows"]["added"]
    assert len(envelope.polygon_b) == (4 if added else 2)
    ggv = ggv_for(0.8)
    directions = DIRECTIONS[np.cos(DIRECTIONS) < 0]
    for speed in (10.0, 20.0, 40.0):
        inner = radius_by_margins(envelope, speed, directions)
        assert np.max(inner / ggv.radius_along(speed, directions)) <= 1 + 1e-6


def summary_start_speed(_path) -> float:
    return load_scenario("paper-lap").start_speed


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--envelope", "no-such-envelope"], "neither a preset"),
        (["--controller", "paper", "--planner", "no-such-planner"], "unknown planner"),
    ],
)
def test_bad_options_get_a_message_naming_them(args, message, capsys, tmp_path):
    code = main(["run", "paper-lap", *args, "--time-limit", "1", "--out", str(tmp_path)])
    assert code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("mu", ["-0.5", "3", "nan", "wet"])
def test_a_bad_mu_is_refused_by_the_parser_naming_it(mu, capsys, tmp_path):
    with pytest.raises(SystemExit) as stop:
        main(["run", "paper-lap", "--mu", mu, "--time-limit", "1", "--out", str(tmp_path)])
    assert stop.value.code == 2
    assert "argument --mu: must be" in capsys.readouterr().err


def test_help_lists_every_builtin_scenario_and_planner(capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "400")  # no line wrapping inside a name
    with pytest.raises(SystemExit):
        build_parser().parse_args(["run", "-h"])
    text = capsys.readouterr().out
    for name in (*BUILTIN, *AVAILABLE):
        assert name in text


def test_one_default_controller_everywhere():
    """The runner's default controller is the command line's and the Setup's default."""
    import numpy as np

    from closed_loop.runner import RunConfig, run_closed_loop
    from controllers.by_name import DEFAULT_CONTROLLER, make_controller
    from experiments.setup import Setup
    from nearlimit.envelope import identified_envelope
    from planner_qss import QssTracker
    from sim.vehicle import VehicleParams

    assert build_parser().parse_args(["run", "paper-lap"]).controller == DEFAULT_CONTROLLER
    assert Setup().controller == DEFAULT_CONTROLLER
    scenario = load_scenario("esses")
    envelope = identified_envelope()
    config = RunConfig(time_limit=1.0)

    def steering(controller):
        result = run_closed_loop(
            QssTracker(scenario.path, envelope),
            scenario.path,
            envelope,
            start_speed=scenario.start_speed,
            controller=controller,
            config=config,
        )
        return result.trace.column("steer")

    def named(name):
        return make_controller(name, VehicleParams(), 1.0, config.control_period)

    by_default = steering(None)
    np.testing.assert_array_equal(by_default, steering(named(DEFAULT_CONTROLLER)))
    other = "paper" if DEFAULT_CONTROLLER != "paper" else "stanley"
    assert not np.array_equal(by_default, steering(named(other)))


def test_the_benchmark_report_is_strict_json():
    """NaN (a converged planner's cost gap to itself) is written as null."""
    from experiments.cli.bench import _strict_json

    report = {"planners": {"nlp-converged": {"cost_gap_median": float("nan"), "p95_ms": 4.0}}}
    text = json.dumps(_strict_json(report), allow_nan=False)
    assert json.loads(text)["planners"]["nlp-converged"] == {"cost_gap_median": None, "p95_ms": 4.0}


def test_a_guarded_planner_needs_its_scenario_and_a_bare_one_does_not():
    """The benchmark builds bare planners (no scenario); asking for the guard without one is
    a clear error raised before anything is built."""
    from experiments.planners import UnknownPlannerError, make_planner
    from nearlimit.envelope import identified_envelope

    envelope = identified_envelope()
    with pytest.raises(UnknownPlannerError, match="needs the scenario"):
        make_planner("scp", envelope)
    bare = make_planner("scp", envelope, stall_escape=False, safety_guard=False)
    assert bare.name == "scp" and not hasattr(bare, "planner")


@pytest.mark.parametrize("name", ["nlp", "nlp-converged", "scp", "kinematic"])
def test_the_double_integrators_planners_plan_with_the_point_mass_unless_told(name):
    """nlp and scp plan with the point mass by default and with eq. (7) under
    ``point_mass=False`` (``--no-point-mass``); the bicycle is the bicycle either way. Read off
    the plan each returns, not the planner's attribute."""
    from experiments.planners import make_planner
    from nearlimit.envelope import identified_envelope
    from nearlimit.horizon import prepare_request
    from nearlimit.path import paper_path

    envelope, path = identified_envelope(), paper_path()
    xy = path.position(50.0)
    request = prepare_request(
        [xy[0], xy[1], float(path.heading_at(50.0)), 15.0, 0.0, 0.0],
        path,
        envelope,
        1.0,
        s_hint=50.0,
    )
    models = []
    for point_mass in (True, False):
        planner = make_planner(
            name, envelope, stall_escape=False, safety_guard=False, point_mass=point_mass
        )
        plan = planner.plan(request)
        assert plan.success, plan.message
        models.append((plan.model, plan.states.shape[1]))
    if name == "kinematic":
        assert models == [("kinematic-bicycle", 5)] * 2
    else:
        assert models == [("point-mass", 5), ("double-integrator", 7)]


def test_no_point_mass_is_a_run_option():
    from experiments.cli.parser import build_parser
    from experiments.cli.run_options import setup_from

    args = build_parser().parse_args(["run", "paper-lap", "--no-point-mass"])
    assert setup_from(args).point_mass is False
    assert setup_from(build_parser().parse_args(["run", "paper-lap"])).point_mass is True


@pytest.mark.parametrize("period", ["0", "-0.1", "0.015", "fast"])
def test_a_bad_replanning_period_is_refused_naming_it(period, capsys, tmp_path):
    with pytest.raises(SystemExit) as stop:
        main(["run", "paper-lap", "--replan-period", period, "--out", str(tmp_path)])
    assert stop.value.code == 2
    assert "argument --replan-period:" in capsys.readouterr().err


def test_the_replanning_period_sets_how_often_the_loop_replans():
    """1 s of driving replans 10 times at the paper's 0.1 s, 20 at 0.05 s, 50 at 0.02 s."""
    from experiments.comparison import run_planner
    from experiments.scenario import load_scenario
    from experiments.setup import Setup

    scenario = load_scenario("paper-lap")
    for period, plans in ((0.1, 10), (0.05, 20), (0.02, 50)):
        result, _ = run_planner(
            scenario, "qss-tracker", time_limit=1.0, setup=Setup(replan_period=period)
        )
        assert result.plans == plans and len(result.solve_times) == plans
