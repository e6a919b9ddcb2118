"""planner_nlp: constraint satisfaction (hypothesis), behaviour, failures and bad requests."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nearlimit.cost import MpcWeights
from nearlimit.envelope import identified_envelope
from nearlimit.horizon import GRAVITY, HorizonConfig, prepare_request
from nearlimit.models import double_integrator, kinematic_bicycle
from nearlimit.obstacles import CircleObstacle, footprint_clearance, place_obstacle
from nearlimit.path import Arc, ReferencePath, Straight, paper_path
from nearlimit.planning import DI
from planner_nlp import NlpPlanner, NlpSettings

ENV = identified_envelope()
PAPER = paper_path()
STRAIGHT = ReferencePath.from_segments([Straight(400.0)])


@pytest.fixture(scope="module")
def planners():
    return {
        "converged": NlpPlanner(mode="converged", gamma=ENV.gamma),
        "realtime": NlpPlanner(mode="realtime", gamma=ENV.gamma),
        "bicycle": NlpPlanner(model="kinematic-bicycle", mode="converged", gamma=ENV.gamma),
        "bicycle-realtime": NlpPlanner(model="kinematic-bicycle", mode="realtime", gamma=ENV.gamma),
    }


def _request(path, s, speed, offset=0.0, heading_error=0.0, obstacles=(), time=0.0, mu=1.0):
    xy = path.offset_point(s, offset)
    state = [xy[0], xy[1], float(path.heading_at(s)) + heading_error, speed, 0.0, 0.0]
    return prepare_request(state, path, ENV, mu, obstacles=obstacles, time=time, s_hint=s)


paths = st.one_of(
    st.builds(
        lambda r, left: ReferencePath.from_segments(
            [Straight(20.0), Arc(r, 3.0 if left else -3.0)]
        ),
        st.floats(10.0, 200.0),
        st.booleans(),
    ),
    st.just(STRAIGHT),
    st.just(PAPER),
)


def _check_plan(plan, request, model, tol):
    env = request.envelope
    states, controls = plan.states, plan.controls
    for k in range(request.steps):
        if model == "double-integrator":
            f = double_integrator(states[k], controls[k], ENV.gamma)
        else:
            f = kinematic_bicycle(states[k], controls[k], 1.156, 1.423)
        assert np.max(np.abs(states[k + 1] - states[k] - request.step * f)) <= 1e-6
    assert np.all(np.diff(plan.sigma) >= -1e-9)
    if model == "double-integrator":
        margins = env.margins(controls, request.v0)
        assert margins.min() >= -tol
        # u_psi = gamma u_y: the yaw-rate increments follow the lateral accelerations.
        assert np.allclose(
            np.diff(states[:, DI.VPSI]), request.step * ENV.gamma * controls[:, 1], atol=1e-9
        )
    else:
        assert np.all(controls[:, 0] >= request.a_min - tol) and np.all(
            controls[:, 0] <= request.a_max + tol
        )
        assert np.all(np.abs(controls[:, 1]) <= 0.6 + tol)


@settings(max_examples=12)
@given(
    path=paths,
    share=st.floats(0.05, 0.8),
    speed=st.floats(2.0, 35.0),
    offset=st.floats(-1.0, 1.0),
    heading_error=st.floats(-0.2, 0.2),
)
def test_every_plan_satisfies_dynamics_and_envelope(
    planners, path, share, speed, offset, heading_error
):
    request = _request(path, share * path.length, speed, offset, heading_error)
    for name, tol in (("converged", 1e-6), ("realtime", 1e-9), ("bicycle", 1e-6)):
        planner = planners[name]
        planner.reset()
        plan = planner.plan(request)
        assert plan.success, plan.message
        assert plan.max_violation <= 1e-5
        _check_plan(plan, request, planner.model, tol)


def test_obstacle_slack_is_zero_when_the_obstacle_is_well_aside(planners):
    far = place_obstacle(CircleObstacle(60.0, 9.0, 1.0), STRAIGHT)
    planner = planners["converged"]
    planner.reset()
    plan = planner.plan(_request(STRAIGHT, 20.0, 15.0, obstacles=(far,)))
    assert plan.success
    assert plan.cost_terms["obstacle"] <= 1e-6  # interior point: O_tol ~ 1e-5 off its bound 0


def test_straight_from_10_mps_accelerates_at_a_max(planners):
    request = _request(STRAIGHT, 10.0, 10.0)
    for name in ("converged", "realtime"):
        planners[name].reset()
        plan = planners[name].plan(request)
        assert plan.accel[:5] == pytest.approx(np.full(5, request.a_max), rel=0.02)
        assert np.all(np.diff(plan.speed) > 0)
        assert plan.speed[-1] <= request.v_max + 1e-6


@pytest.mark.parametrize("mode", ["converged", "realtime"])
@pytest.mark.parametrize("radius", [15.0, 40.0, 120.0])
def test_speed_on_a_circle_holds_the_stage_speed_cap(planners, mode, radius):
    """The cap the planner applies, in closed form (nearlimit.horizon): on a circle the
    lateral limit sqrt(beta R) is the same at every stage, so the per-stage targets (QSS
    over the window at ``NlpSettings.stage_speed_factor`` = 0.95 of it) are
    min(v0 + a_max(v0) T, 0.95 sqrt(beta R)) at every stage; the request's single v_max is
    min(v0 + a_max(v0) T, sqrt(beta R)), 5.3 % higher. From v0 = 0.8 sqrt(mu g R) the plan
    accelerates to the cap and holds it: measured within 0.05 % of it (both modes, all
    three radii). The 1 % tolerance fails if the cap is loosened by 5 % (factor 0.9975:
    +5.0 %) or the per-stage targets are switched off (v_max: +5.3 %)."""
    path = ReferencePath.from_segments([Arc(radius, 5.0)])
    request = _request(path, 5.0, 0.8 * np.sqrt(1.0 * GRAVITY * radius))
    v0, horizon = request.v0, request.horizon
    assert request.v_max == pytest.approx(
        min(np.sqrt(ENV.beta * radius), v0 + horizon * ENV.a_max(v0)), rel=1e-12
    )
    cap = min(0.95 * np.sqrt(ENV.beta * radius), v0 + horizon * ENV.a_max(v0))
    assert cap < 0.9 * np.sqrt(GRAVITY * radius)  # well below the friction limit mu g
    planner = planners[mode]
    planner.reset()
    plan = planner.plan(request)
    assert plan.success, plan.message
    assert plan.speed_target == pytest.approx(np.full(request.steps, cap), rel=1e-9)
    assert plan.speed.max() <= 1.01 * cap
    assert plan.speed[-1] >= 0.99 * cap  # it does reach the cap: the bound is not idle


def test_plan_goes_around_an_obstacle_on_the_path(planners):
    obstacle = place_obstacle(CircleObstacle(45.0, 0.0, 1.0), STRAIGHT)
    request = _request(STRAIGHT, 10.0, 12.0, obstacles=(obstacle,))
    planner = planners["converged"]
    planner.reset()
    plan = planner.plan(request)
    assert plan.success
    # It passes on the left (the rule for an obstacle centred on a straight) and the car's
    # footprint, aligned with the road, stays clear of the circle.
    beside = np.argmin(np.abs(plan.xy[:, 0] - 45.0))
    assert plan.xy[beside, 1] > 2.0
    clearance = footprint_clearance(plan.xy, 0.0, 2.254, 0.805, (45.0, 0.0), 1.0)
    assert clearance.min() > 0.0
    # Our default w_o = 1e4 keeps the plan outside the soft parabola; with the paper's
    # weights the footprint still clears the circle.
    assert obstacle.parabola(plan.xy[:, 0], plan.xy[:, 1]).max() <= 0.05
    paper = NlpPlanner(
        mode="converged", gamma=ENV.gamma, settings=NlpSettings(weights=MpcWeights.paper())
    )
    paper_plan = paper.plan(request)
    assert paper_plan.success
    assert footprint_clearance(paper_plan.xy, 0.0, 2.254, 0.805, (45.0, 0.0), 1.0).min() > 0.0


def test_bicycle_baseline_solves_the_same_requests(planners):
    for s in (20.0, 100.0, 330.0, 480.0):
        request = _request(PAPER, s, 12.0)
        for name in ("bicycle", "bicycle-realtime"):
            planners[name].reset()
            plan = planners[name].plan(request)
            assert plan.success and plan.model == "kinematic-bicycle"


def test_warm_start_reduces_iterations(planners):
    planner = planners["converged"]
    planner.reset()
    first = planner.plan(_request(PAPER, 100.0, 12.0))
    later = planner.plan(_request(PAPER, 100.0 + 1.2, 12.0, time=0.1))
    assert later.iterations < first.iterations


def test_non_finite_state_gives_a_braking_fallback(planners):
    request = _request(STRAIGHT, 10.0, 10.0)
    bad = replace(request, state=np.array([np.nan, 0.0, 0.0, 10.0, 0.0, 0.0]))
    planner = planners["realtime"]
    planner.reset()
    plan = planner.plan(bad)
    assert not plan.success and plan.fallback
    assert "not finite" in plan.message


def test_zero_length_horizon_is_rejected():
    request = _request(STRAIGHT, 10.0, 10.0)
    with pytest.raises(ValueError, match="horizon and step must be > 0"):
        replace(request, horizon=0.0)


def test_request_from_another_horizon_config_is_rejected(planners):
    request = prepare_request(
        [0, 0, 0, 10, 0, 0], STRAIGHT, ENV, 1.0, config=HorizonConfig(reference="poly")
    )
    with pytest.raises(ValueError, match="pieces"):
        planners["realtime"].plan(request)


def test_more_obstacles_than_slots_keeps_the_nearest_and_says_so(planners):
    obstacles = tuple(
        place_obstacle(CircleObstacle(30.0 + 6 * i, 6.0, 0.5), STRAIGHT) for i in range(6)
    )
    planner = planners["converged"]
    planner.reset()
    plan = planner.plan(_request(STRAIGHT, 10.0, 10.0, obstacles=obstacles))
    assert plan.success
    assert "2 obstacles beyond the 4 slots were ignored" in plan.message


def test_failed_solve_falls_back_and_resets_the_warm_start():
    failing = NlpPlanner(
        mode="converged", gamma=ENV.gamma, settings=NlpSettings(ipopt_max_iterations=1)
    )
    first = failing.plan(_request(PAPER, 50.0, 12.0))
    assert not first.success and first.fallback and first.model == "double-integrator"
    assert first.accel[0] < 0  # no previous plan: brake along the reference
    assert failing._warm is None
    second = failing.plan(_request(PAPER, 51.2, 12.0, time=0.1))
    assert second.fallback and second.t[0] == pytest.approx(0.1)
    # The previous (braking) plan, shifted by 0.1 s.
    assert second.speed[0] == pytest.approx(first.sample(0.1)[2])
