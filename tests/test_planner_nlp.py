"""planner_nlp: constraint satisfaction (hypothesis), behaviour, failures and bad requests."""

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nearlimit.car import CarGeometry
from nearlimit.cost import MpcWeights
from nearlimit.data_files import CACHE_ENV
from nearlimit.envelope import identified_envelope
from nearlimit.horizon import GRAVITY, HorizonConfig, prepare_request
from nearlimit.models import (
    KB,
    MODEL_INDICES,
    double_integrator,
    kinematic_bicycle,
    point_mass_step,
)
from nearlimit.obstacles import CircleObstacle, footprint_clearance, place_obstacle
from nearlimit.path import Arc, ReferencePath, Straight, paper_path
from nearlimit.plan_acceleration import planned_acceleration
from nearlimit.planning import DI
from planner_nlp import NlpPlanner, NlpSettings
from planner_nlp.compiled import compiled
from planner_nlp.planner import MODEL_TAGS
from planner_nlp.problem import (
    RESIDUALS,
    build_problem,
    make_layout,
    pack_parameters,
    stage_data,
)
from planner_nlp.sqp import GaussNewtonSqp
from planner_nlp.stage import StageParameters, build_stage_functions, constants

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
        "point-mass": NlpPlanner(model="point-mass", mode="realtime", gamma=ENV.gamma),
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
            step = request.step * double_integrator(states[k], controls[k], ENV.gamma)
        elif model == "point-mass":
            step = point_mass_step(states[k], controls[k], request.step) - states[k]
        else:
            step = request.step * kinematic_bicycle(states[k], controls[k], 1.156, 1.423)
        assert np.max(np.abs(states[k + 1] - states[k] - step)) <= 1e-6
    assert np.all(np.diff(plan.sigma) >= -1e-9)
    if model in ("double-integrator", "point-mass"):
        assert env.margins(controls, request.v0).min() >= -tol
    if model == "double-integrator":
        # u_psi = gamma u_y: the yaw-rate increments follow the lateral accelerations.
        assert np.allclose(
            np.diff(states[:, DI.VPSI]), request.step * ENV.gamma * controls[:, 1], atol=1e-9
        )
    elif model == "kinematic-bicycle":
        assert np.all(controls[:, 0] >= request.a_min - tol) and np.all(
            controls[:, 0] <= request.a_max + tol
        )
        assert np.all(np.abs(controls[:, 1]) <= 0.6 + tol)
        # The envelope holds the bicycle's own acceleration, read off its states: along, the
        # speed's increments; across, the speed times the heading's rate (its Euler step).
        along = np.diff(states[:, KB.V]) / request.step
        across = states[:-1, KB.V] * np.diff(states[:, KB.PSI]) / request.step
        assert env.margins(np.column_stack([along, across]), request.v0).min() >= -tol
        assert states[1:, KB.V].min() >= -tol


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
    for name, tol in (
        ("converged", 1e-6),
        ("realtime", 1e-9),
        ("bicycle", 1e-6),
        ("bicycle-realtime", 1e-7),
        ("point-mass", 1e-9),
    ):
        planner = planners[name]
        planner.reset()
        plan = planner.plan(request)
        assert plan.success, plan.message
        assert plan.max_violation <= 1e-5
        _check_plan(plan, request, planner.model, tol)


def _curve_request(radius, left, share, speed_share):
    """A request entering (``share`` of 40 m into) an arc of ``radius`` m after a 60 m
    straight, at ``speed_share`` of its lateral limit sqrt(beta R), with the car's own yaw
    rate v / R."""
    path = ReferencePath.from_segments([Straight(60.0), Arc(radius, 2.5 if left else -2.5)])
    s = 60.0 + share * 40.0
    speed = speed_share * np.sqrt(ENV.beta * radius)
    yaw_rate = (1 if left else -1) * speed / radius
    xy = path.position(s)
    state = [xy[0], xy[1], float(path.heading_at(s)), speed, 0.0, yaw_rate]
    return prepare_request(state, path, ENV, 1.0, s_hint=s)


def _planned_reach_share(planner, request):
    """The largest acceleration of ``planner``'s plan's positions (second differences over
    the steps, as the plant meets them) over the envelope's reach."""
    planner.reset()
    plan = planner.plan(request)
    assert plan.success, plan.message
    return planned_acceleration(plan).max() / max(ENV.alpha, ENV.beta)


@settings(max_examples=12)
@given(
    radius=st.floats(20.0, 150.0),
    left=st.booleans(),
    share=st.floats(0.3, 1.0),
    speed_share=st.floats(0.6, 1.1),
)
def test_point_mass_plans_move_within_the_envelope(planners, radius, left, share, speed_share):
    """Entering and driving a curve: the point mass's positions accelerate by no more than the
    envelope's reach, 1 % for the Euler steps' chords."""
    request = _curve_request(radius, left, share, speed_share)
    assert _planned_reach_share(planners["point-mass"], request) <= 1.01


@pytest.mark.parametrize("radius", [20.0, 80.0, 150.0])
def test_eq7_plans_ask_for_more_than_the_envelope_where_the_point_mass_does_not(planners, radius):
    """The power of the test above: halfway into the curve at 0.9 of its lateral limit,
    eq. (7)'s body turns at its v_psi on top of u and its plan asks for more than 1.1 times
    the envelope's reach (docs/design.md, pitfall 29); the point mass's does not."""
    request = _curve_request(radius, True, 0.5, 0.9)
    assert _planned_reach_share(planners["realtime"], request) > 1.1
    assert _planned_reach_share(planners["point-mass"], request) <= 1.01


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
def test_speed_on_a_circle_holds_the_stage_speed_cap(mode, radius):
    """The cap the planner applies, in closed form (nearlimit.horizon): on a circle the
    lateral limit sqrt(beta R) is the same at every stage, so the per-stage targets (QSS
    over the window at ``NlpSettings.stage_speed_factor`` of it, 0.95 here) are
    min(v0 + a_max(v0) T, 0.95 sqrt(beta R)) at every stage; the request's single v_max is
    min(v0 + a_max(v0) T, sqrt(beta R)), 5.3 % higher. From v0 = 0.8 sqrt(mu g R) the plan
    accelerates to the cap and holds it: measured within 0.05 % of it (both modes, all
    three radii). The 1 % tolerance fails if the factor is not applied (+5.3 %) or the
    per-stage targets are switched off (v_max: +5.3 %)."""
    factor = 0.95
    path = ReferencePath.from_segments([Arc(radius, 5.0)])
    request = _request(path, 5.0, 0.8 * np.sqrt(1.0 * GRAVITY * radius))
    v0, horizon = request.v0, request.horizon
    assert request.v_max == pytest.approx(
        min(np.sqrt(ENV.beta * radius), v0 + horizon * ENV.a_max(v0)), rel=1e-12
    )
    cap = min(factor * np.sqrt(ENV.beta * radius), v0 + horizon * ENV.a_max(v0))
    assert cap < 0.9 * np.sqrt(GRAVITY * radius)  # well below the friction limit mu g
    planner = NlpPlanner(
        mode=mode, gamma=ENV.gamma, settings=NlpSettings(stage_speed_factor=factor)
    )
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


# ---------------------------------------------------------------- the per-stage form (issue 16)
def _whole_and_stage(model, request, sigma):
    """The whole-reference NLP's residuals, constraints and their Jacobians as one CasADi
    function of (w, p), and the per-stage functions the real-time planner runs (compiled as
    it uses them), with the request's per-stage data at the predicted arc lengths ``sigma``."""
    layout = make_layout(model, request.steps, 48, 3, 4)
    nlp, residual, _ = build_problem(
        model, request.steps, request.step, ENV.gamma, MpcWeights(), 48, 3, 4, CarGeometry()
    )
    whole = ca.Function(
        "whole",
        [nlp["x"], nlp["p"]],
        [residual, ca.jacobian(residual, nlp["x"]), nlp["g"], ca.jacobian(nlp["g"], nlp["x"])],
    )
    functions = compiled(
        f"nlp_{MODEL_TAGS[model]}_k15_o3_s4",
        build_stage_functions(model, layout).all(),
    )
    data = stage_data(request, layout, model, sigma, 15.0, None, 1.105, None)
    return layout, whole, functions, data


@pytest.mark.parametrize("model", ["double-integrator", "kinematic-bicycle", "point-mass"])
def test_per_stage_functions_equal_the_whole_reference_nlp(model):
    """At any iterate, each stage on its own reference piece gives the whole NLP's residuals,
    constraints, Jacobians, Gauss-Newton Hessian and gradient: at 30 m/s the horizon's states
    run over more than 30 of the 48 spline pieces, each stage on its own (checked), with an
    obstacle in view and
    the road's corridor, at random controls (a wrong piece moves p_X by metres)."""
    obstacle = place_obstacle(CircleObstacle(*PAPER.position(300.0), 1.0), PAPER)
    request = prepare_request(
        np.concatenate([PAPER.position(260.0), [float(PAPER.heading_at(260.0)), 30.0, 0, 0]]),
        PAPER,
        ENV,
        1.0,
        obstacles=(obstacle,),
        s_hint=260.0,
        road_half_width=5.0,
    )
    rng = np.random.default_rng(7)
    layout, whole, functions, data = _whole_and_stage(model, request, np.linspace(0, 90, 16))
    x0 = data.x0
    c = constants(request.step, ENV.gamma, CarGeometry(), MpcWeights(), 1e-6)
    s_index = MODEL_INDICES[model].s
    for _ in range(4):
        w = rng.normal(0.0, 1.0, layout.n_w) * np.tile([2.0, 0.05], layout.n_w // 2)
        r0, jr0, g0, jg0 = (np.asarray(v) for v in whole(w, pack_parameters(request, data)))
        states = np.asarray(functions["rollout"](x0, w, c))
        pieces = request.ref_x.piece_index(states[s_index, 1:])
        assert len(set(pieces)) == request.steps and pieces[-1] - pieces[0] > 30
        parameters = StageParameters(layout, data, request, s_index)
        parameters.select(states.T)
        residuals, g = (np.asarray(v) for v in functions["values"](x0, w, parameters.matrix.T, c))
        hessian, gradient, jac_g, g_qp = (
            np.asarray(v) for v in functions["qp_data"](x0, w, parameters.matrix.T, c)
        )
        # The whole NLP's residuals are grouped by term over the stages; the stages' by stage.
        single = len(RESIDUALS) - 1  # one row per stage each; then the controls' nu rows
        by_term = np.concatenate([*residuals[:single], residuals[single:].T.ravel()])
        assert by_term == pytest.approx(r0.ravel(), abs=1e-9)
        assert g.ravel() == pytest.approx(g0.ravel(), abs=1e-9)
        assert g_qp.ravel() == pytest.approx(g0.ravel(), abs=1e-9)
        assert np.max(np.abs(jac_g - jg0)) <= 1e-9 * max(1.0, np.max(np.abs(jg0)))
        h0 = 2 * jr0.T @ jr0 + 1e-6 * np.eye(layout.n_w)
        assert np.max(np.abs(hessian - h0)) <= 1e-9 * np.max(np.abs(h0))
        assert gradient.ravel() == pytest.approx(2 * jr0.T @ r0.ravel(), rel=1e-9, abs=1e-9)


def _whole_reference_sqp(whole, params, w, lbx, ubx, lbg, ubg, iterations):
    """The real-time scheme on the whole-reference NLP, written out as the reference: full
    Gauss-Newton steps, H = 2 J_r^T J_r + 1e-6 I, QPs by DAQP (CasADi's plain call)."""
    qp = None
    for _ in range(iterations):
        r, jr, g, jg = (np.asarray(v) for v in whole(w, params))
        hessian = ca.DM(2 * jr.T @ jr + 1e-6 * np.eye(w.size))
        jac_g = ca.DM(jg)
        qp = qp or ca.conic("ref", "daqp", {"h": hessian.sparsity(), "a": jac_g.sparsity()})
        g = g.ravel()
        step = qp(
            h=hessian,
            g=2 * jr.T @ r.ravel(),
            a=jac_g,
            lbx=lbx - w,
            ubx=ubx - w,
            lba=lbg - g,
            uba=ubg - g,
        )["x"]
        w = w + np.asarray(step).ravel()
    return w


@pytest.mark.parametrize("s, speed", [(100.0, 12.0), (260.0, 30.0)])
def test_per_stage_sqp_takes_the_whole_reference_nlps_steps(planners, s, speed):
    """The per-stage SQP (pieces chosen again at every iterate) takes the same steps as the
    same scheme on the whole-reference NLP, from the converged plan's neighbourhood (its
    controls perturbed) with an obstacle on the path and the road's corridor: 5 and 12
    iterations agree to 1e-7. At 30 m/s the states run over 25 of the 48 spline pieces and the
    iterates move across piece boundaries (checked)."""
    obstacle = place_obstacle(CircleObstacle(*PAPER.position(s + 40.0), 1.0), PAPER)
    xy = PAPER.position(s)
    request = prepare_request(
        [xy[0], xy[1], float(PAPER.heading_at(s)), speed, 0.0, 0.0],
        PAPER,
        ENV,
        1.0,
        obstacles=(obstacle,),
        s_hint=s,
        road_half_width=5.0,
    )
    converged = planners["converged"]
    converged.reset()
    reference = converged.plan(request)
    model = "double-integrator"
    layout, whole, functions, data = _whole_and_stage(model, request, reference.sigma)
    c = constants(request.step, ENV.gamma, CarGeometry(), MpcWeights(), 1e-6)
    sqp = GaussNewtonSqp(functions, c, layout, (("daqp", {"error_on_fail": False}),))
    planner = planners["realtime"]
    lbx, ubx = planner._variable_bounds(request)
    lbg, ubg = planner._lbg, planner._ubg
    rng = np.random.default_rng(3)
    controls = reference.controls + rng.normal(0.0, 0.3, reference.controls.shape)
    w0 = layout.join_w(controls, np.zeros((layout.steps, 2)) + 0.1)
    first = request.ref_x.piece_index(sqp.states(data.x0, w0)[1:, DI.S])
    for iterations in (5, 12):
        parameters = StageParameters(layout, data, request, DI.S)
        result = sqp.solve(w0, data.x0, parameters, lbx, ubx, lbg, ubg, iterations, tolerance=0.0)
        expected = _whole_reference_sqp(
            whole, pack_parameters(request, data), w0, lbx, ubx, lbg, ubg, iterations
        )
        assert result.iterations == iterations and result.status == "max_iterations"
        assert result.w == pytest.approx(expected, abs=1e-7)
    last = request.ref_x.piece_index(sqp.states(data.x0, result.w)[1:, DI.S])
    assert np.any(first != last)  # some stage ended on another piece than it started on
    if speed > 20.0:
        assert last[-1] - last[0] >= 20


def test_compiled_functions_are_cached_and_fall_back_without_a_compiler(
    monkeypatch, tmp_path, caplog
):
    """A compiled library is written once under $NEARLIMIT_CACHE_DIR/planner_nlp and loaded
    from there afterwards (not rebuilt); without a C compiler the functions run on CasADi's
    virtual machine, with a warning, and give the same values."""
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    x = ca.SX.sym("x", 2)
    square = ca.Function("square_sum", [x], [ca.sumsqr(x) + 3 * x[0]], ["x"], ["y"])
    first = compiled("nlp_test_cache", (square,))
    libraries = list((tmp_path / "planner_nlp").glob("nlp_test_cache_*.so"))
    assert len(libraries) == 1 and first["square_sum"].is_a("External")
    stamp = libraries[0].stat().st_mtime_ns
    again = compiled("nlp_test_cache", (square,))
    assert libraries[0].stat().st_mtime_ns == stamp
    assert float(again["square_sum"](np.array([1.0, 2.0]))) == pytest.approx(8.0, abs=1e-12)
    monkeypatch.setattr("planner_nlp.compiled.c_compiler", lambda: None)
    with caplog.at_level("WARNING", logger="planner_nlp.compiled"):
        fallback = compiled("nlp_test_cache", (square,))
    assert not fallback["square_sum"].is_a("External")
    assert "virtual machine" in caplog.text
    assert float(fallback["square_sum"](np.array([1.0, 2.0]))) == pytest.approx(8.0, abs=1e-12)
