"""planner_convex: DPP, one compiled program and one Clarabel solver updated in place (each
solve as a fresh CVXPY solve), convex constraints, the linearizations, agreement with the
converged NLP, failure behaviour."""

from dataclasses import replace

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nearlimit.envelope import identified_envelope
from nearlimit.horizon import STAGE_SPEED_FACTOR, prepare_request
from nearlimit.models import PM, double_integrator, point_mass_step
from nearlimit.obstacles import CircleObstacle, bounding_parabola, place_obstacle
from nearlimit.path import Arc, ReferencePath, Straight, paper_path
from nearlimit.plan_acceleration import planned_acceleration
from planner_convex import ScpPlanner, ScpSettings
from planner_convex.linearize import (
    DOUBLE_INTEGRATOR,
    POINT_MASS,
    parabola_planes,
    rollout,
    step_jacobians,
)
from planner_convex.subproblem import ClarabelSettings
from planner_nlp import NlpPlanner, NlpSettings

ENV = identified_envelope()
PAPER = paper_path()
STRAIGHT = ReferencePath.from_segments([Straight(400.0)])


@pytest.fixture(scope="module")
def scp():
    return ScpPlanner(gamma=ENV.gamma)


@pytest.fixture(scope="module")
def scp_point_mass():
    return ScpPlanner(gamma=ENV.gamma, model="point-mass")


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


def _recording(planner):
    """Wrap ``planner.subproblem.solve``: returns the list it appends (values, solution) to."""
    solves, solve = [], planner.subproblem.solve

    def record(values):
        solution = solve(values)
        solves.append(({name: np.array(value) for name, value in values.items()}, solution))
        return solution

    planner.subproblem.solve = record
    return solves


def test_one_compiled_program_and_one_clarabel_solver_updated_in_place():
    planner = ScpPlanner(gamma=ENV.gamma)
    assert planner.subproblem.problem.is_dpp()
    obstacle = place_obstacle(CircleObstacle(45.0, 0.0, 1.0), STRAIGHT)
    planner.plan(_request(STRAIGHT, 10.0, 12.0, obstacles=(obstacle,)))
    planner.plan(_request(PAPER, 100.0, 14.0, time=0.1))  # no obstacle: its planes are 0
    assert planner.subproblem.solver_builds == 1
    planner.reset()  # the guard's cold start: the solver stays
    planner.plan(_request(PAPER, 20.0, 12.0, time=0.2))
    assert planner.subproblem.solver_builds == 1
    planner.forget_solver_memory()
    planner.plan(_request(PAPER, 20.0, 12.0, time=0.3))
    assert planner.subproblem.solver_builds == 2


def test_the_updated_solver_solves_each_subproblem_as_a_fresh_cvxpy_solve():
    """Subproblems with and without obstacle planes (exact zeros in the data), solved one
    after the other by the one persistent solver, against CVXPY's whole chain and a new
    Clarabel solver, each from scratch, both at tight tolerances."""
    planner = ScpPlanner(
        gamma=ENV.gamma, settings=ScpSettings(solver=ClarabelSettings(tolerance=1e-9))
    )
    solves = _recording(planner)
    obstacle = place_obstacle(CircleObstacle(45.0, 0.0, 1.0), STRAIGHT)
    planner.plan(_request(STRAIGHT, 10.0, 12.0, obstacles=(obstacle,)))
    planner.plan(_request(STRAIGHT, 11.2, 12.0, obstacles=(obstacle,), time=0.1))
    planner.reset()
    planner.plan(_request(PAPER, 100.0, 14.0, time=0.2))
    assert len(solves) >= 5 and all(solution.solved for _, solution in solves)
    assert any(np.any(values["gx"] != 0) for values, _ in solves)
    assert any(np.all(values["gx"] == 0) for values, _ in solves)
    sub = planner.subproblem
    for values, solution in solves:
        for name, value in values.items():
            sub.parameters[name].value = value
        sub.problem.solve(solver=cp.CLARABEL, tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9)
        assert sub.problem.status == cp.OPTIMAL
        controls = sub.problem.var_dict["u"].value
        assert np.max(np.abs(solution.controls - controls)) <= 1e-4  # m/s^2


def test_program_data_is_cvxpys_apply_parameters():
    """ProgramData's shortcut against CVXPY's own application of the parameter program, with
    random values and with exact zeros (which must keep A's pattern)."""
    sub = ScpPlanner(gamma=ENV.gamma).subproblem
    program, data_map = sub._program, sub._data_map
    rng = np.random.default_rng(3)
    patterns = []
    for scale in (1.0, 0.0):
        by_id = {p.id: scale * rng.normal(size=p.shape) for p in sub.parameters.values()}
        q, A, b = data_map.apply(data_map.parameter_vector(by_id))
        q_ref, _, A_ref, b_ref = program.apply_parameters(by_id)
        np.testing.assert_allclose(q, q_ref, atol=1e-12)
        np.testing.assert_allclose(A.toarray(), -A_ref.toarray(), atol=1e-12)
        np.testing.assert_allclose(b, b_ref, atol=1e-12)
        patterns.append((A.indptr.copy(), A.indices.copy(), A.nnz))
    assert patterns[1][2] == patterns[0][2] > 0
    assert all(np.array_equal(a, b) for a, b in zip(patterns[0][:2], patterns[1][:2], strict=True))


@settings(max_examples=20)
@given(
    seed=st.integers(0, 2**32 - 1),
    speed=st.floats(0.0, 40.0),
    heading=st.floats(-np.pi, np.pi),
)
def test_rollout_is_the_step_by_step_euler_recursion(seed, speed, heading):
    rng = np.random.default_rng(seed)
    controls = rng.normal(0.0, 5.0, size=(15, 2))
    x0 = np.array([*rng.normal(0.0, 100.0, 2), heading, speed, *rng.normal(0.0, 1.0, 2), 0.0])
    expected = [x0]
    for u in controls:
        expected.append(expected[-1] + 0.2 * double_integrator(expected[-1], u, ENV.gamma))
    np.testing.assert_array_equal(rollout(x0, controls, 0.2, ENV.gamma), np.array(expected))


@pytest.mark.parametrize("model", [DOUBLE_INTEGRATOR, POINT_MASS], ids=lambda m: m.name)
def test_step_jacobians_are_the_model_linearized(model):
    """Against central differences of the model's discrete step in nearlimit.models (Euler for
    the double integrator, the midpoint rule for the point mass), and
    zero outside the entries the subproblem models."""
    rng = np.random.default_rng(5)
    controls = rng.normal(0.0, 3.0, size=(15, 2))
    start = {
        DOUBLE_INTEGRATOR: [3.0, -2.0, 0.4, 12.0, 0.5, 0.1, 0.0],
        POINT_MASS: [3.0, -2.0, 0.4, 6.0, 0.0],
    }
    states = rollout(np.array(start[model]), controls, 0.2, ENV.gamma, model)
    A, B, c = step_jacobians(states, controls, 0.2, ENV.gamma, model)

    def next_state(x, u):
        if model is POINT_MASS:
            return point_mass_step(x, u, 0.2)
        return x + 0.2 * double_integrator(x, u, ENV.gamma)

    n = model.nx
    for k in range(15):
        x, u = states[k], controls[k]
        for j, e in enumerate(np.eye(n) * 1e-6):
            np.testing.assert_allclose(
                A[k][:, j], (next_state(x + e, u) - next_state(x - e, u)) / 2e-6, atol=1e-7
            )
        for j, e in enumerate(np.eye(2) * 1e-6):
            np.testing.assert_allclose(
                B[k][:, j], (next_state(x, u + e) - next_state(x, u - e)) / 2e-6, atol=1e-7
            )
        np.testing.assert_allclose(A[k] @ x + B[k] @ u + c[k], states[k + 1], atol=1e-9)
    outside_A = np.ones((n, n), bool) & ~np.eye(n, dtype=bool)
    outside_A[tuple(np.array(model.state_entries).T)] = False
    outside_B = np.ones((n, 2), bool)
    outside_B[tuple(np.array(model.control_entries).T)] = False
    assert np.all(A[:, outside_A] == 0) and np.all(B[:, outside_B] == 0)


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
    _planned_within_envelope_and_dynamics(
        scp, request, lambda x, u, h: x + h * double_integrator(x, u, ENV.gamma)
    )


def _planned_within_envelope_and_dynamics(planner, request, next_state):
    """``planner``'s plan for ``request`` (reset first): successful, inside the envelope, its
    steps ``next_state`` (state, control, h) -> the state h s later exact, sigma not falling."""
    planner.reset()
    plan = planner.plan(request)
    assert plan.success, plan.message
    assert request.envelope.margins(plan.controls, request.v0).min() >= -1e-6
    for k in range(request.steps):
        step = next_state(plan.states[k], plan.controls[k], request.step)
        assert np.max(np.abs(plan.states[k + 1] - step)) <= 1e-9
    assert np.all(np.diff(plan.sigma) >= -1e-9)
    return plan


@settings(max_examples=10)
@given(
    path=paths, share=st.floats(0.05, 0.8), speed=st.floats(2.0, 35.0), offset=st.floats(-1.0, 1.0)
)
def test_point_mass_plans_satisfy_the_envelope_the_dynamics_and_move_within_grip(
    scp_point_mass, path, share, speed, offset
):
    """The point mass's plans: its midpoint steps exactly, the envelope, never backwards, and
    positions that accelerate by no more than the envelope's reach (1 % for the chords)."""
    request = _request(path, share * path.length, speed, offset)
    plan = _planned_within_envelope_and_dynamics(scp_point_mass, request, point_mass_step)
    assert plan.states[:, PM.V].min() >= -1e-6
    assert planned_acceleration(plan).max() <= 1.01 * max(ENV.alpha, ENV.beta)


def test_iterated_to_tolerance_the_point_mass_scp_meets_its_converged_nlp():
    """The two transcriptions of the point mass (CVXPY's linearizations, CasADi's NLP) reach
    the same optimum on a request entering the paper's first curve."""
    request = _request(PAPER, 90.0, 12.0)
    paper_targets = NlpSettings(stage_speed_bounds=False)
    reference = NlpPlanner(
        model="point-mass", mode="converged", gamma=ENV.gamma, settings=paper_targets
    ).plan(request)
    tight = ScpPlanner(
        gamma=ENV.gamma,
        settings=ScpSettings(max_iterations=60, tolerance=1e-7, stage_speed_bounds=False),
        model="point-mass",
    )
    plan = tight.plan(request)
    assert plan.success and reference.success
    assert np.max(np.hypot(*(plan.xy - reference.xy).T)) <= 0.05
    assert plan.cost == pytest.approx(reference.cost, rel=5e-3)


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
        raise Exception("injected")  # what Clarabel raises on data it cannot take

    monkeypatch.setattr(planner.subproblem, "_updated_solver", broken)
    plan = planner.plan(_request(PAPER, 20.0, 12.0))
    assert not plan.success and plan.fallback and "injected" in plan.message
    bad = replace(_request(PAPER, 20.0, 12.0), state=np.array([np.nan, 0, 0, 10.0, 0, 0]))
    assert not planner.plan(bad).success


def test_a_solve_short_of_clarabels_tolerances_is_not_used():
    """Two interior-point iterations cannot reach the tolerances: Clarabel stops at its
    iteration limit, and that iterate is neither planned with nor linearized around."""
    capped = ScpSettings(solver=ClarabelSettings(max_iterations=2))
    planner = ScpPlanner(gamma=ENV.gamma, settings=capped)
    plan = planner.plan(_request(PAPER, 20.0, 12.0))
    assert not plan.success and plan.fallback and "MaxIterations" in plan.message


def test_subproblem_values_are_checked():
    planner = ScpPlanner(gamma=ENV.gamma)
    solves = _recording(planner)
    planner.plan(_request(PAPER, 20.0, 12.0))
    values = dict(solves[0][0])
    values["g0"] = np.full_like(values["g0"], np.nan)
    solution = planner.subproblem.solve(values)
    assert not solution.solved and "g0" in solution.status
    del values["g0"]
    with pytest.raises(ValueError, match="missing \\['g0'\\]"):
        planner.subproblem.solve(values)
    values["g0"] = np.zeros(3)
    with pytest.raises(ValueError, match="g0: shape"):
        planner.subproblem.solve(values)


CURVE_AHEAD = ReferencePath.from_segments([Straight(25.0), Arc(20.0, np.pi)])


@pytest.mark.parametrize("make", ["nlp", "scp"])
def test_per_stage_speed_targets_accelerate_until_the_curve_asks_to_brake(make):
    """Pitfall 4: with the paper's one v_max the plan never exceeds the curve's speed on the
    straight before it; with per-stage targets it accelerates, and still reaches the curve
    at its speed f sqrt(beta R) (f = STAGE_SPEED_FACTOR; both planners share the targets).
    Solved to convergence:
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
    v_curve = STAGE_SPEED_FACTOR * np.sqrt(request.envelope.beta * 20.0)
    in_curve = staged.sigma + request.s0 >= 25.0
    assert np.all(staged.speed[in_curve] <= v_curve + 0.5)
