"""planner_convex: DPP and single compilation, convex constraints, conservative
linearization, agreement with the converged NLP, failure behaviour."""

from dataclasses import replace

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nearlimit.envelope import identified_envelope
from nearlimit.horizon import prepare_request
from nearlimit.models import double_integrator
from nearlimit.obstacles import CircleObstacle, bounding_parabola, place_obstacle
from nearlimit.path import Arc, ReferencePath, Straight, paper_path
from planner_convex import ScpPlanner, ScpSettings
from planner_convex.linearize import parabola_planes
from planner_nlp import NlpPlanner, NlpSettings

ENV = identified_envelope()
PAPER = paper_path()
STRAIGHT = ReferencePath.from_segments([Straight(400.0)])


@pytest.fixture(scope="module")
def scp():
    return ScpPlanner(gamma=ENV.gamma)


def _request(path, s, speed, offset=0.0, obstacles=(), time=0.0):
    xy = path.offset_point(s, offset)
    return prepare_request(
        [xy[0], xy[1], float(path.heading_at(s)), speed, 0.0, 0.0],
        path,
        ENV,
        1.0,
        obstacles=obstacles,
        time=time,
        s_hint=s,
    )


def test_subproblem_is_dpp_and_compiled_once(scp):
    assert scp.problem.is_dpp()
    scp.reset()
    scp.plan(_request(PAPER, 20.0, 12.0))
    program = scp.problem._cache.param_prog
    assert program is not None
    scp.plan(_request(PAPER, 100.0, 14.0, time=0.1))
    assert scp.problem._cache.param_prog is program  # re-solved with new values, not rebuilt


paths = st.one_of(
    st.builds(
        lambda r: ReferencePath.from_segments([Straight(20.0), Arc(r, 3.0)]), st.floats(15.0, 200.0)
    ),
    st.just(STRAIGHT),
    st.just(PAPER),
)


@settings(max_examples=10)
@given(
    path=paths, share=st.floats(0.05, 0.8), speed=st.floats(2.0, 35.0), offset=st.floats(-1.0, 1.0)
)
def test_plans_satisfy_the_convex_constraints_and_the_dynamics(scp, path, share, speed, offset):
    request = _request(path, share * path.length, speed, offset)
    scp.reset()
    plan = scp.plan(request)
    assert plan.success, plan.message
    assert request.envelope.margins(plan.controls, request.v0).min() >= -1e-6
    for k in range(request.steps):
        step = plan.states[k] + request.step * double_integrator(
            plan.states[k], plan.controls[k], ENV.gamma
        )
        assert np.max(np.abs(plan.states[k + 1] - step)) <= 1e-9
    assert np.all(np.diff(plan.sigma) >= -1e-9)


@given(
    centre=st.tuples(st.floats(-50, 50), st.floats(-50, 50)),
    radius=st.floats(0.3, 3.0),
    heading=st.floats(-np.pi, np.pi),
    side=st.sampled_from([1, -1]),
    at=st.tuples(st.floats(-60, 60), st.floats(-60, 60)),
    point=st.tuples(st.floats(-60, 60), st.floats(-60, 60)),
)
def test_linearized_parabola_is_conservative(centre, radius, heading, side, at, point):
    parabola = bounding_parabola(centre, radius, heading, side)
    coefficients = np.array(parabola.coefficients)[None, None, :]
    g0, gx, gy = parabola_planes(
        coefficients, np.ones((1, 1)), np.array([at[0]]), np.array([at[1]])
    )
    plane = g0[0, 0] + gx[0, 0] * point[0] + gy[0, 0] * point[1]
    assert plane >= parabola(*point) - 1e-9 * (1 + abs(plane))


def test_iterated_to_tolerance_the_scp_meets_the_converged_nlp():
    # The paper's single v_max: per-stage targets depend on each planner's own first guess.
    request = _request(PAPER, 90.0, 12.0)
    paper_targets = NlpSettings(stage_speed_bounds=False)
    reference = NlpPlanner(mode="converged", gamma=ENV.gamma, settings=paper_targets).plan(request)
    tight = ScpPlanner(
        gamma=ENV.gamma,
        settings=ScpSettings(max_iterations=60, tolerance=1e-7, stage_speed_bounds=False),
    )
    plan = tight.plan(request)
    assert plan.success and reference.success
    assert np.max(np.hypot(*(plan.xy - reference.xy).T)) <= 0.05
    assert plan.cost == pytest.approx(reference.cost, rel=5e-3)


def test_obstacle_on_the_path_is_avoided(scp):
    obstacle = place_obstacle(CircleObstacle(45.0, 0.0, 1.0), STRAIGHT)
    scp.reset()
    plan = scp.plan(_request(STRAIGHT, 10.0, 12.0, obstacles=(obstacle,)))
    assert plan.success
    assert obstacle.parabola(plan.xy[:, 0], plan.xy[:, 1]).max() <= 0.1


def test_failed_subproblem_falls_back_without_raising(monkeypatch):
    planner = ScpPlanner(gamma=ENV.gamma)

    def broken(*args, **kwargs):
        raise cp.error.SolverError("injected")

    monkeypatch.setattr(planner.problem, "solve", broken)
    plan = planner.plan(_request(PAPER, 20.0, 12.0))
    assert not plan.success and plan.fallback and "injected" in plan.message
    bad = replace(_request(PAPER, 20.0, 12.0), state=np.array([np.nan, 0, 0, 10.0, 0, 0]))
    assert not planner.plan(bad).success


CURVE_AHEAD = ReferencePath.from_segments([Straight(25.0), Arc(20.0, np.pi)])


@pytest.mark.parametrize("make", ["nlp", "scp"])
def test_per_stage_speed_targets_accelerate_until_the_curve_asks_to_brake(make):
    """Pitfall 4: with the paper's one v_max the plan never exceeds the curve's speed on the
    straight before it; with per-stage targets it accelerates, and still reaches the curve
    at its speed 0.95 sqrt(beta R) (both planners share the targets). Solved to convergence:
    this tests the problem, not the real-time iteration caps. The NLP takes the targets from
    its first guess, so it solves twice, as in closed loop where the guess is the last plan."""

    def planner(stage):
        if make == "nlp":
            settings = NlpSettings(stage_speed_bounds=stage)
            return NlpPlanner(mode="converged", gamma=ENV.gamma, settings=settings)
        settings = ScpSettings(stage_speed_bounds=stage, max_iterations=30, tolerance=1e-6)
        return ScpPlanner(gamma=ENV.gamma, settings=settings)

    request = _request(CURVE_AHEAD, 0.0, 10.0)
    staged_planner = planner(True)
    staged_planner.plan(request)
    paper, staged = planner(False).plan(request), staged_planner.plan(request)
    assert paper.success and staged.success
    assert np.max(paper.speed) <= request.v_max + 0.2
    assert np.max(staged.speed) >= request.v_max + 1.0
    v_curve = 0.95 * np.sqrt(request.envelope.beta * 20.0)
    in_curve = staged.sigma + request.s0 >= 25.0
    assert np.all(staged.speed[in_curve] <= v_curve + 0.5)
