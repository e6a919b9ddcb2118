"""The MPC one stage at a time: the graph of one stage, mapped over the horizon (issue 16).

The whole NLP (:func:`planner_nlp.problem.build_problem`) evaluates the request's whole
reference spline at every stage, a 48-way ``if_else`` chain of cubics (260 000 SX
instructions with the condensed Jacobians). Here each stage gets its own piece of the
reference as parameters: its knot and coefficients, chosen numerically at the stage's
predicted arc length (:class:`StageParameters`), and re-chosen at every iterate. The
residuals and their Jacobian at an iterate are then those of the whole reference exactly:
the ``if_else`` chain's value and derivative at sigma are those of the piece holding sigma,
the one :meth:`nearlimit.reference.PiecewisePolynomial.piece_index` picks. A solution that
moves across a piece boundary between iterations is linearized on its new piece at the next
iterate, as the whole NLP would linearize it. ``tests/test_planner_nlp.py`` checks the
residuals, Jacobians and solutions of the two forms against each other.

The functions (:func:`build_stage_functions`, CasADi MX):

- ``rollout(x0, w, c) -> states (nx, K+1)``: eq. (11b) as ``mapaccum`` of one Euler step;
- ``values(x0, w, P, c) -> residuals (n_r, K), g (n_g,)``: the stage terms
  (:func:`planner_nlp.problem.stage_terms`) ``map``-ped over the stages, g in the whole
  NLP's block order (envelope, obstacles, road);
- ``qp_data(x0, w, P, c) -> H, gradient, A, g``: the Gauss-Newton QP of the condensed
  problem, H = 2 J_r^T J_r + regularization I, gradient 2 J_r^T r, A = dg/dw.

w is the condensed variable vector of :class:`planner_nlp.problem.Layout` (controls, then
slacks), P the per-stage parameters (n_p, K), one column per stage (:data:`STAGE_PARAMETERS`),
c the constants (:func:`constants`): the step, gamma, the bicycle's l_f and l_r, the square
roots of the weights and the regularization, so one compiled library serves every setting of
them (:mod:`planner_nlp.compiled`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from nearlimit.car import CarGeometry
from nearlimit.cost import MpcWeights
from nearlimit.planning import PlanRequest
from numerics.symbolic import casadi_numpy
from planner_nlp.problem import (
    ENVELOPE_SIZE,
    RESIDUALS,
    ROAD_ROWS,
    SLACKS,
    Layout,
    Model,
    StageData,
    envelope_accelerations,
    next_state,
    polynomial_eval,
    stage_terms,
)

CONSTANTS = ("step", "gamma", "cg_to_front", "cg_to_rear", *(f"root_{n}" for n in RESIDUALS))
CONSTANTS += ("regularization",)


def stage_parameter_sizes(layout: Layout) -> dict[str, int]:
    """Rows of one stage's parameter column, in order: the speed target (m/s), the envelope,
    the reference piece (its knot, m, and the p_X, p_Y coefficients, lowest order first), the
    obstacle parabolas and mask, the road corridor, the passing line's offset."""
    return {
        "v_max": 1,
        "envelope": ENVELOPE_SIZE,
        "knot": 1,
        "cx": layout.order + 1,
        "cy": layout.order + 1,
        "obstacles": 6 * layout.slots,
        "mask": layout.slots,
        "road": 4,
        "passing": 1,
    }


def _offsets(layout: Layout) -> dict[str, slice]:
    offsets, start = {}, 0
    for name, size in stage_parameter_sizes(layout).items():
        offsets[name] = slice(start, start + size)
        start += size
    return offsets


def constants(
    step: float, gamma: float, car: CarGeometry, weights: MpcWeights, regularization: float
) -> np.ndarray:
    """The constant input c of the stage functions, in the order of :data:`CONSTANTS`."""
    roots = [np.sqrt(getattr(weights, name)) for name in RESIDUALS]
    return np.array([step, gamma, car.cg_to_front, car.cg_to_rear, *roots, regularization])


@dataclass(frozen=True)
class StageFunctions:
    """The CasADi functions of the per-stage form (module docstring)."""

    rollout: ca.Function
    values: ca.Function
    qp_data: ca.Function

    def all(self) -> tuple[ca.Function, ...]:
        return (self.rollout, self.values, self.qp_data)


@casadi_numpy()
def build_stage_functions(model: Model, layout: Layout) -> StageFunctions:
    """The functions of the module docstring for ``model`` on ``layout`` (steps, order and
    obstacle slots; the number of reference pieces does not enter).

    One Euler step and one stage's terms are SX functions of that stage's symbols; the
    horizon strings K calls of them together. The condensed Jacobians come from the
    sensitivity of the states to w, S_{k+1} = A_k S_k + B_k E_k (S_0 = 0; A_k, B_k the
    step's Jacobians, E_k picking u_k out of w), times each stage's sparse Jacobians in
    x_{k+1}: 40 000 instructions where automatic differentiation of the composed graph
    needed 53 000 (measured while building this)."""
    nx, nu, steps = layout.nx, layout.nu, layout.steps
    c = ca.SX.sym("c", len(CONSTANTS))
    euler, stage = _stage_functions(model, layout, c)
    x, u = euler.sx_in(0), euler.sx_in(1)
    step_jacobians = ca.Function(
        "step_jacobians",
        [x, u, c],
        [ca.jacobian(euler(x, u, c), x), ca.jacobian(euler(x, u, c), u)],
    )
    x_next, slack, p = stage.sx_in(0), stage.sx_in(2), stage.sx_in(3)
    r_k, g_k = stage(x_next, u, slack, p, c)
    stage_jacobians = ca.Function(
        "stage_jacobians",
        [x_next, u, slack, p, c],
        [ca.jacobian(out, arg) for out in (r_k, g_k) for arg in (x_next, u, slack)],
    )

    w = ca.SX.sym("w", layout.n_w)
    x0 = ca.SX.sym("x0", nx)
    P = ca.SX.sym("P", p.numel(), steps)
    controls = ca.reshape(w[: steps * nu], nu, steps)
    slacks = ca.reshape(w[steps * nu :], len(SLACKS), steps)
    states = [x0]
    sensitivity = ca.SX(nx, layout.n_w)
    residuals, constraints, jac_r, jac_g = [], [], [], []
    for k in range(steps):
        u_k, s_k = controls[:, k], slacks[:, k]
        pick_u = _selector(layout, nu, k * nu)
        pick_s = _selector(layout, len(SLACKS), steps * nu + k * len(SLACKS))
        a_k, b_k = step_jacobians(states[k], u_k, c)
        sensitivity = ca.mtimes(a_k, sensitivity) + ca.mtimes(b_k, pick_u)
        states.append(euler(states[k], u_k, c))
        r_value, g_value = stage(states[k + 1], u_k, s_k, P[:, k], c)
        r_x, r_u, r_s, g_x, g_u, g_s = stage_jacobians(states[k + 1], u_k, s_k, P[:, k], c)
        residuals.append(r_value)
        constraints.append(g_value)
        jac_r.append(ca.mtimes(r_x, sensitivity) + ca.mtimes(r_u, pick_u) + ca.mtimes(r_s, pick_s))
        jac_g.append(ca.mtimes(g_x, sensitivity) + ca.mtimes(g_u, pick_u) + ca.mtimes(g_s, pick_s))
    rows = _block_major(layout)
    r = ca.vertcat(*residuals)
    g = ca.vertcat(*constraints)[rows]
    jac_r = ca.vertcat(*jac_r)
    hessian = 2 * ca.mtimes(jac_r.T, jac_r) + c[-1] * ca.SX.eye(layout.n_w)
    return StageFunctions(
        rollout=ca.Function(
            "rollout", [x0, w, c], [ca.horzcat(*states)], ["x0", "w", "c"], ["states"]
        ),
        values=ca.Function(
            "values",
            [x0, w, P, c],
            [ca.horzcat(*residuals), g],
            ["x0", "w", "P", "c"],
            ["residuals", "g"],
        ),
        qp_data=ca.Function(
            "qp_data",
            [x0, w, P, c],
            [hessian, 2 * ca.mtimes(jac_r.T, r), ca.vertcat(*jac_g)[rows, :], g],
            ["x0", "w", "P", "c"],
            ["hessian", "gradient", "jacobian_g", "g"],
        ),
    )


def _stage_functions(model: Model, layout: Layout, c: ca.SX) -> tuple[ca.Function, ca.Function]:
    """One Euler step ``(x_k, u_k, c) -> x_{k+1}`` and one stage's terms
    ``(x_{k+1}, u_k, slacks_k, p_k, c) -> (residuals, g)`` (g in the stage's block order:
    envelope, obstacles, road), SX."""
    nx, nu = layout.nx, layout.nu
    const = dict(zip(CONSTANTS, ca.vertsplit(c), strict=True))
    x, u = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
    dynamics = next_state(
        model, x, u, const["step"], const["gamma"], const["cg_to_front"], const["cg_to_rear"]
    )
    euler = ca.Function("euler_step", [x, u, c], [dynamics])

    x_next, slack = ca.SX.sym("x_next", nx), ca.SX.sym("slacks", len(SLACKS))
    p = ca.SX.sym("p", sum(stage_parameter_sizes(layout).values()))
    part = {name: p[index] for name, index in _offsets(layout).items()}
    coeffs_x = [part["cx"][i] for i in range(layout.order + 1)]
    coeffs_y = [part["cy"][i] for i in range(layout.order + 1)]

    def reference(sigma):
        u_local = sigma - part["knot"]
        return polynomial_eval(u_local, coeffs_x), polynomial_eval(u_local, coeffs_y)

    roots = {name: const[f"root_{name}"] for name in RESIDUALS}
    residuals, g_env, g_obs, g_road = stage_terms(
        model,
        x_next,
        u,
        slack,
        part["v_max"],
        part["envelope"],
        reference,
        part["obstacles"],
        part["mask"],
        part["road"],
        part["passing"],
        roots,
        layout.slots,
        envelope_accelerations(
            model, x_next, u, const["step"], const["cg_to_front"], const["cg_to_rear"]
        ),
    )
    residual = ca.vertcat(*(row for name in RESIDUALS for row in residuals[name]))
    stage = ca.Function(
        "stage", [x_next, u, slack, p, c], [residual, ca.vertcat(g_env, g_obs, g_road)]
    )
    return euler, stage


def _selector(layout: Layout, size: int, start: int) -> ca.DM:
    """(size, n_w): picks w[start : start + size]."""
    pick = ca.DM(size, layout.n_w)
    for i in range(size):
        pick[i, start + i] = 1.0
    return pick


def _block_major(layout: Layout) -> list[int]:
    """Rows of the stage-major constraint vector (stage 0's rows, stage 1's, ...) in the whole
    NLP's block order: every stage's envelope rows, then obstacle rows, then road rows."""
    per_stage = layout.n_env + layout.slots + ROAD_ROWS
    order, start = [], 0
    for _, rows in layout.g_blocks:
        order += [k * per_stage + start + i for k in range(layout.steps) for i in range(rows)]
        start += rows
    return order


class StageParameters:
    """The per-stage parameters P of one solve, (n_p, K), stored stage-major as (K, n_p).

    Everything but the reference pieces is fixed for the solve (:class:`StageData`);
    :meth:`select` puts in each stage the piece of p_X and p_Y holding that stage's arc
    length. ``matrix`` is the array the stage functions read (bound once, updated in place);
    ``seen_slots`` says which obstacle slots some stage sees, ``road_bounded`` whether the
    road has edges, ``polygon_rows`` how many of the envelope's polygon rows are its own.
    """

    def __init__(self, layout: Layout, data: StageData, request: PlanRequest, s_index: int):
        self._offsets = _offsets(layout)
        self._reference_x = request.ref_x
        self._coeffs_x, self._coeffs_y = request.ref_x.coeffs, request.ref_y.coeffs
        self._s_index = s_index
        self.matrix = np.zeros((layout.steps, sum(stage_parameter_sizes(layout).values())))
        rows = self.matrix
        rows[:, self._offsets["v_max"]] = data.v_max[:, None]
        rows[:, self._offsets["envelope"]] = data.envelope
        rows[:, self._offsets["obstacles"]] = data.obstacles.reshape(layout.steps, -1)
        rows[:, self._offsets["mask"]] = data.mask
        rows[:, self._offsets["road"]] = data.road
        rows[:, self._offsets["passing"]] = data.passing[:, None]
        self.seen_slots = tuple(bool(seen) for seen in data.mask.any(axis=0))
        self.road_bounded = data.road_bounded
        self.polygon_rows = data.polygon_rows

    def select(self, states: np.ndarray) -> None:
        """Put in stage k the reference piece holding the arc length of state k + 1;
        ``states`` (K+1, nx)."""
        piece = self._reference_x.piece_index(states[1:, self._s_index])
        self.matrix[:, self._offsets["knot"]] = self._reference_x.knots[piece][:, None]
        self.matrix[:, self._offsets["cx"]] = self._coeffs_x[piece]
        self.matrix[:, self._offsets["cy"]] = self._coeffs_y[piece]
