"""Transcription of the paper's MPC, eqs. (11), (13), (14), into CasADi: one stage's terms, and
the whole NLP built from them.

Single shooting: the decision variables are the controls u_k and the obstacle slacks
O_tol_k (k = 0..K-1); the states follow from x(t0) (eq. 11c) by the explicit-Euler steps
of eq. (11b), x_{k+1} = x_k + h f(x_k, u_k) (the point mass: its midpoint step,
:func:`nearlimit.models.point_mass_step`), as expressions of the controls, so the
dynamics hold exactly by construction. This is the condensed form ACADO solves (the
paper's setup): 3 variables per stage instead of 10. Constraints per stage (blocks): the
envelope on u_k (eqs. 11d-11g: ellipse and polygon as inequalities, the a_min/a_max and
steering bounds as variable bounds); O_tol_k >= p_o(X_{k+1}, Y_{k+1}) for every obstacle
slot, with O_tol >= 0 (the soft collision constraint, eq. 14d); beyond the paper, the road
corridor's two half-planes |n_k . p_{k+1} - c_k| - w_k <= R_tol_k, R_tol >= 0
(:mod:`nearlimit.corridor`), with the road slack charged w_r R_tol^2.

The slacks v_tol, X_tol, Y_tol of eqs. (14a)-(14c) are eliminated: each enters the cost
squared and is bounded below by an absolute value only, so at the optimum
v_tol = |v_max - v_x|, X_tol = |X - p_X(s)|, Y_tol = |Y - p_Y(s)| and the cost terms
equal w_v (v_max - v_x)^2, w_X (X - p_X(s))^2, w_Y (Y - p_Y(s))^2: the paper's optimum
with 6 fewer inequalities per stage.

The paper sums the cost over k = 0..K-1, which charges the fixed x_0 and leaves x_K and
u_{K-1} free; we charge the states k = 1..K, the same number of terms, shifted by one.
A small weight on the controls (``MpcWeights.control``, default 1e-4) makes the solution
unique where the tracking cost is flat; set it to 0 for the paper's cost.

One stage's residuals and constraints are written once (:func:`stage_terms`, with the
dynamics step :func:`next_state`): :func:`build_problem` strings them into the whole NLP
over the request's whole reference (IPOPT solves it: the converged planner), and
:mod:`planner_nlp.stage` maps them over the stages with each stage's own piece of the
reference as parameters (the real-time SQP).

Everything that changes between solves is a parameter: x(t0), v_max, the envelope, the
reference's knots and coefficients, and ``obstacle_slots`` parabolas (unused slots hold
p = -1, which no slack can feel). a_min(v0), a_max(v0) are variable bounds. The numbers
behind them are computed once per solve (:func:`stage_data`) and packed for either form.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

from nearlimit.car import CarGeometry
from nearlimit.corridor import road_corridor
from nearlimit.cost import MpcWeights
from nearlimit.envelope import POLYGON_ROWS, AccelerationEnvelope
from nearlimit.horizon import stage_speed_bounds
from nearlimit.models import (
    DIU,
    KB,
    KBU,
    MODEL_INDICES,
    STANDSTILL_MODELS,
    bicycle_acceleration,
    double_integrator,
    kinematic_bicycle,
    model_state,
    point_mass_step,
)
from nearlimit.passing_line import request_offsets
from nearlimit.planning import PlanRequest
from nearlimit.stage_obstacles import stage_parabolas
from numerics.symbolic import casadi_numpy

Model = Literal["double-integrator", "kinematic-bicycle", "point-mass"]
SLACKS = ("O_tol", "R_tol")  # obstacle slack (eq. 14d), road-corridor slack (ours)
ROAD_ROWS = 2  # corridor half-planes per stage (nearlimit.corridor)
ENVELOPE_SIZE = 2 + 3 * POLYGON_ROWS  # alpha, beta, A (POLYGON_ROWS x 2), b (POLYGON_ROWS)
# The cost terms, in residual order (``control`` last: it has nu rows per stage).
RESIDUALS = ("speed", "x", "y", "obstacle", "road", "overspeed", "control")


@dataclass(frozen=True)
class Layout:
    """Sizes of the problem's blocks."""

    steps: int  # K
    nx: int
    nu: int
    pieces: int  # reference pieces
    order: int  # reference polynomial order
    slots: int  # obstacle slots
    n_env: int  # envelope inequalities per stage

    @property
    def n_w(self) -> int:
        return self.steps * (self.nu + len(SLACKS))

    def split_w(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(controls (K, nu), slacks (K, 2)) from the flat variable vector."""
        w = np.asarray(w).ravel()
        a = self.steps * self.nu
        return w[:a].reshape(self.steps, self.nu), w[a:].reshape(self.steps, len(SLACKS))

    def join_w(self, controls, slacks) -> np.ndarray:
        return np.concatenate([np.ravel(controls), np.ravel(slacks)])

    @property
    def g_blocks(self) -> tuple[tuple[str, int], ...]:
        """(name, rows per stage) of the constraint blocks, in order."""
        return (("envelope", self.n_env), ("obstacles", self.slots), ("road", ROAD_ROWS))


def make_layout(model: Model, steps: int, pieces: int, order: int, slots: int) -> Layout:
    """The layout of ``model``'s problem: 7 states, 2 controls and 1 + POLYGON_ROWS envelope
    rows (the ellipse, the padded polygon) per stage for the double integrator, 5, 2 and
    2 + POLYGON_ROWS (and the standstill row) for the point mass and the bicycle."""
    nx = 7 if model == "double-integrator" else 5
    n_env = 1 + POLYGON_ROWS + (model in STANDSTILL_MODELS)  # -v_{k+1} <= 0 after the envelope
    nu = 2
    return Layout(steps, nx, nu, pieces, order, slots, n_env)


def envelope_accelerations(model: Model, x_next, control, step, cg_to_front, cg_to_rear):
    """(u_x, u_y), m/s^2: what the envelope bounds in stage k (symbols). The controls for the
    double integrator and the point mass; the bicycle's acceleration
    (:func:`nearlimit.models.bicycle_acceleration`) at its speed v_k = v_{k+1} - h a_k, the
    one its Euler step turns at (eq. 11b; from ``x_next`` and h = ``step`` s)."""
    if model != "kinematic-bicycle":
        return control[DIU.UX], control[DIU.UY]
    start = ca.vertcat(*(x_next[i] for i in range(KB.V)), x_next[KB.V] - step * control[KBU.A])
    along, across = ca.vertsplit(bicycle_acceleration(start, control, cg_to_front, cg_to_rear))
    return along, across


def next_state(model: Model, state, control, step, gamma, cg_to_front, cg_to_rear):
    """x_{k+1} from x_k under u_k, h = ``step`` s (symbols, CasADi in its numpy mode; the
    constants may be symbols too): the explicit-Euler step of eq. (11b),
    x_k + h f(x_k, u_k), for the double integrator with gamma (rad/m) and the bicycle with
    l_f, l_r (m); the point mass's midpoint step (:func:`nearlimit.models.point_mass_step`)."""
    if model == "double-integrator":
        return state + step * double_integrator(state, control, gamma)
    if model == "point-mass":
        return point_mass_step(state, control, step)
    return state + step * kinematic_bicycle(state, control, cg_to_front, cg_to_rear)


def polynomial_eval(u, coeffs):
    """sum_k coeffs[k] u^k by Horner's rule (coeffs lowest order first; symbols or numbers)."""
    value = coeffs[len(coeffs) - 1]
    for k in range(len(coeffs) - 2, -1, -1):
        value = value * u + coeffs[k]
    return value


def piecewise_eval(sigma, knots, coeffs):
    """p(sigma) of :class:`~nearlimit.reference.PiecewisePolynomial` on CasADi symbols.

    knots: (P + 1,) symbols, coeffs: (P, n + 1) symbols (lowest order first). The last piece
    whose knot is at or below sigma is used (the first and last extrapolate).
    """
    pieces, terms = coeffs.shape

    def piece(j):
        return polynomial_eval(sigma - knots[j], [coeffs[j, k] for k in range(terms)])

    value = piece(0)
    for j in range(1, pieces):
        value = ca.if_else(sigma >= knots[j], piece(j), value)
    return value


def stage_terms(
    model: Model,
    x_next,
    control,
    slacks,
    v_max,
    env,
    reference,
    obstacles,
    mask,
    road,
    passing,
    root_weights,
    slots: int,
    accelerations,
):
    """One stage's cost residuals and constraints, eqs. (13), (11d)-(11g), (14d) and the road
    corridor, on CasADi symbols.

    x_next: x_{k+1} (nx,); control: u_k (nu,); slacks: [O_tol_k, R_tol_k]; v_max: the stage's
    speed target (m/s); env: (ENVELOPE_SIZE,) [alpha, beta, A (POLYGON_ROWS x 2, column-major),
    b (POLYGON_ROWS)] (:meth:`nearlimit.envelope.AccelerationEnvelope.padded_polygon`); reference:
    sigma -> (p_X(sigma), p_Y(sigma)) in m; obstacles: (slots * 6,) parabola coefficients;
    mask: (slots,), 1 where the stage sees the slot's obstacle; road: (4,) [normal (2),
    lower, upper] of the corridor (m); passing: the passing line's offset (m) along the
    corridor's normal, where eq. (13) puts the stage's reference point
    (:mod:`nearlimit.passing_line`); root_weights: the square roots of the weights by residual
    name (numbers or symbols); accelerations: (u_x, u_y) the envelope bounds
    (:func:`envelope_accelerations`). Returns ({name in ``RESIDUALS``: residual rows}, g_env
    (n_env,): the ellipse (<= 1), the polygon (<= 0) and for the point mass and the bicycle
    -v_{k+1} (<= 0),
    g_obs (slots,), g_road (2,)); the cost is the sum of the squared residuals.
    """
    alpha, beta = env[0], env[1]
    rows = POLYGON_ROWS
    A = ca.reshape(env[2 : 2 + 2 * rows], rows, 2)
    b = env[2 + 2 * rows : 2 + 3 * rows]
    ux, uy = accelerations  # the point mass's and the bicycle's (a_t, a_n): PMU's order
    g_env = ca.vertcat(
        (ux / alpha) ** 2 + (uy / beta) ** 2,
        *(A[k, 0] * ux + A[k, 1] * uy - b[k] for k in range(rows)),
    )
    index = MODEL_INDICES[model]
    px, py, psig, pv = x_next[index.x], x_next[index.y], x_next[index.s], x_next[index.speed]
    if model in STANDSTILL_MODELS:
        g_env = ca.vertcat(g_env, -pv)
    ref_x, ref_y = reference(psig)
    o_tol, r_tol = slacks[0], slacks[1]
    obstacle_rows = []
    for j in range(slots):
        c = obstacles[6 * j : 6 * j + 6]
        value = c[0] + c[1] * px + c[2] * py + c[3] * px * px + c[4] * px * py + c[5] * py * py
        obstacle_rows.append(o_tol - mask[j] * value)
    g_obs = ca.vertcat(*obstacle_rows) if obstacle_rows else ca.SX(0, 1)
    across = road[0] * px + road[1] * py
    g_road = ca.vertcat(r_tol - (across - road[3]), r_tol + (across - road[2]))
    residuals = {
        "speed": [root_weights["speed"] * (v_max - pv)],
        "x": [root_weights["x"] * (px - ref_x - road[0] * passing)],
        "y": [root_weights["y"] * (py - ref_y - road[1] * passing)],
        "obstacle": [root_weights["obstacle"] * o_tol],
        "road": [root_weights["road"] * r_tol],
        "overspeed": [root_weights["overspeed"] * ca.fmax(pv - v_max, 0.0)],
        "control": [root_weights["control"] * control[i] for i in range(control.numel())],
    }
    return residuals, g_env, g_obs, g_road


@casadi_numpy()
def build_problem(
    model: Model,
    steps: int,
    step: float,
    gamma: float,
    weights: MpcWeights,
    pieces: int,
    order: int,
    slots: int,
    car: CarGeometry,
):
    """The NLP {x, p, f, g} over the whole reference, the cost's residual vector
    (f = |residual|^2, grouped by term in the order of ``RESIDUALS``) and the layout."""
    layout = make_layout(model, steps, pieces, order, slots)
    nx, nu = layout.nx, layout.nu
    w = ca.SX.sym("w", layout.n_w)
    U = ca.reshape(w[: steps * nu], nu, steps).T
    SL = ca.reshape(w[steps * nu :], len(SLACKS), steps).T

    # Parameters: x0 (nx), v_max, env (alpha, beta, A, b: ENVELOPE_SIZE), knots, coeffs x, coeffs y, obstacles.
    p_x0 = ca.SX.sym("x0", nx)
    p_vmax = ca.SX.sym("v_max", steps)  # speed target per stage (one value: the paper)
    p_env = ca.SX.sym("env", ENVELOPE_SIZE)
    p_knots = ca.SX.sym("knots", pieces + 1)
    p_cx = ca.SX.sym("cx", pieces * (order + 1))
    p_cy = ca.SX.sym("cy", pieces * (order + 1))
    p_obs = ca.SX.sym("obs", steps * slots * 6)  # one parabola per stage and slot
    p_mask = ca.SX.sym("mask", steps * slots)  # 1 where stage k sees obstacle slot j
    p_road = ca.SX.sym("road", steps * 4)  # per stage: normal (2), lower, upper (corridor)
    p_passing = ca.SX.sym("passing", steps)  # per stage: the passing line's offset (m)
    params = ca.vertcat(p_x0, p_vmax, p_env, p_knots, p_cx, p_cy, p_obs, p_mask, p_road, p_passing)
    cx = ca.reshape(p_cx, order + 1, pieces).T
    cy = ca.reshape(p_cy, order + 1, pieces).T

    def reference(sigma):
        return piecewise_eval(sigma, p_knots, cx), piecewise_eval(sigma, p_knots, cy)

    root_weights = {name: np.sqrt(getattr(weights, name)) for name in RESIDUALS}

    g_env, g_obs, g_road = [], [], []
    residuals = {name: [] for name in RESIDUALS}
    states = [p_x0]
    for k in range(steps):
        states.append(
            next_state(model, states[k], U[k, :].T, step, gamma, car.cg_to_front, car.cg_to_rear)
        )
        stage_residuals, env_rows, obstacle_rows, road_rows = stage_terms(
            model,
            states[k + 1],
            U[k, :].T,
            SL[k, :].T,
            p_vmax[k],
            p_env,
            reference,
            p_obs[6 * slots * k : 6 * slots * (k + 1)],
            p_mask[slots * k : slots * (k + 1)],
            p_road[4 * k : 4 * (k + 1)],
            p_passing[k],
            root_weights,
            slots,
            envelope_accelerations(
                model, states[k + 1], U[k, :].T, step, car.cg_to_front, car.cg_to_rear
            ),
        )
        for name, rows in stage_residuals.items():
            residuals[name].extend(rows)
        g_env.append(env_rows)
        g_obs.append(obstacle_rows)
        g_road.append(road_rows)
    # The cost is a sum of squares: the Gauss-Newton SQP (planner_nlp.sqp) uses the residuals.
    residual = ca.vertcat(*(ca.vertcat(*r) for r in residuals.values()))
    g = ca.vertcat(*(ca.vertcat(*block) for block in (g_env, g_obs, g_road)))
    nlp = {"x": w, "p": params, "f": ca.sumsqr(residual), "g": g}
    return nlp, residual, layout


@dataclass(frozen=True)
class StageData:
    """The numbers one solve's parameters are made of (:func:`stage_data`), for the whole NLP
    (:func:`pack_parameters`) and the per-stage form (:mod:`planner_nlp.stage`) alike."""

    x0: np.ndarray  # (nx,) initial state in the model's layout, s = 0
    v_max: np.ndarray  # (K,) m/s, speed target of the states k = 1..K
    envelope: np.ndarray  # (ENVELOPE_SIZE,) [alpha, beta, A (column-major), b], m/s^2
    polygon_rows: int  # the envelope's own polygon rows (the others are padding, 0 u <= 1)
    obstacles: np.ndarray  # (K, slots, 6) parabola coefficients per stage and slot
    mask: np.ndarray  # (K, slots) 1 where stage k sees slot j
    road: np.ndarray  # (K, 4) corridor per stage: unit normal (2), lower, upper (m)
    passing: np.ndarray  # (K,) m, the passing line's offset along each stage's normal
    road_bounded: bool  # the road has edges (else the corridor is nearlimit.corridor.UNBOUNDED)
    dropped: int  # obstacles beyond the slots, left out


def stage_data(
    request: PlanRequest,
    layout: Layout,
    model: Model,
    sigma: np.ndarray | None = None,
    window: float = np.inf,
    v_max: np.ndarray | None = None,
    road_inset: float = 0.0,
    positions: np.ndarray | None = None,
) -> StageData:
    """The per-stage numbers of ``request``'s parameters.

    ``v_max`` (K,) is the speed target of each stage (default: the request's single v_max,
    at most its ``speed_target_cap``: :func:`nearlimit.horizon.stage_speed_bounds` without
    arc lengths).
    The road corridor (:func:`nearlimit.corridor.road_corridor`, ``road_inset`` m inside the
    road's edges) is linearized at the closest reference points of the guess's ``positions``
    (K+1, 2), else at ``sigma``, else at the request's s0 for every stage.

    ``sigma`` (K+1,) is the predicted arc length of each state (warm start or first guess):
    with it, stage k sees obstacle j only within ``window`` m of it (:func:`obstacle_mask`)
    and gets its parabola turned as :func:`nearlimit.stage_obstacles.stage_parabolas` says. Without it every stage sees every obstacle as given.
    With ``sigma`` and the request's passing line, each stage's passing offset
    (:func:`nearlimit.passing_line.request_offsets`) is taken at the reference point
    p(sigma_k) along the corridor's normal there (linearized as above: at the guess's
    positions, these normals turn from the normal at sigma_k by the arc-length gap times the
    curvature); without, 0.
    """
    if request.ref_x.pieces != layout.pieces or request.ref_x.order != layout.order:
        raise ValueError(
            f"plan request: reference has {request.ref_x.pieces} pieces of order {request.ref_x.order}, "
            f"the planner was built for {layout.pieces} of order {layout.order} (use the same HorizonConfig)"
        )
    env: AccelerationEnvelope = request.envelope
    polygon_matrix, polygon_rhs = env.padded_polygon()
    env_vec = np.concatenate([[env.alpha, env.beta], polygon_matrix.T.ravel(), polygon_rhs])
    obstacles, mask = stage_parabolas(request, sigma, layout.slots, window)
    stage_sigma = np.zeros(layout.steps) if sigma is None else np.asarray(sigma)[1:]
    stage_xy = None if positions is None else np.asarray(positions)[1:]
    normals, lower, upper = road_corridor(request, stage_sigma, road_inset, stage_xy)
    passing = np.zeros(layout.steps)
    if sigma is not None:
        passing = request_offsets(request, obstacles, mask, stage_sigma, normals, lower, upper)
    return StageData(
        x0=model_state(request.state, model),
        v_max=stage_speed_bounds(request, None) if v_max is None else np.asarray(v_max),
        envelope=env_vec,
        polygon_rows=len(env.polygon_b),
        obstacles=obstacles,
        mask=mask,
        road=np.column_stack([normals, lower, upper]),
        passing=passing,
        road_bounded=bool(np.isfinite(request.road_half_width)),
        dropped=max(len(request.obstacles) - layout.slots, 0),
    )


def pack_parameters(request: PlanRequest, data: StageData) -> np.ndarray:
    """The parameter vector of :func:`build_problem` (the whole reference) for ``request``."""
    return np.concatenate(
        [
            data.x0,
            data.v_max,
            data.envelope,
            request.ref_x.knots,
            request.ref_x.coeffs.ravel(),
            request.ref_y.coeffs.ravel(),
            data.obstacles.ravel(),
            data.mask.ravel(),
            data.road.ravel(),
            data.passing,
        ]
    )
