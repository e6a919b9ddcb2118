"""``ScpPlanner``: the paper's MPC (double integrator) by sequential convex programming.

The planning model is eq. (7) or the point mass in its velocity frame
(:func:`nearlimit.models.point_mass`, whose envelope bounds the motion's own acceleration;
:class:`planner_convex.linearize.ConvexModel`).

Each iteration linearizes around the current trajectory (the previous plan's controls
shifted, or coasting at the first call), which is always a rollout of the nonlinear Euler
dynamics from x(t0), so every linearization point is dynamically feasible: the heading terms
cos psi, sin psi and s_dot = sqrt(v_x^2 + v_y^2) of the dynamics, the reference p_X(s),
p_Y(s) in the tracking cost, the obstacle parabolas (conservative, see
:mod:`planner_convex.linearize`). Kept exactly, as convex constraints: the friction ellipse
(a second-order cone), the polygon, a_min <= u_x <= a_max, u_psi = gamma u_y (in the
dynamics). A proximal term ``trust_weight * (|x - x_bar|^2 + |u - u_bar|^2)`` acts as the
trust region. The SOCP (:mod:`planner_convex.subproblem`) is one CVXPY problem with
Parameters, DPP (asserted), compiled when the planner is built and re-solved by one Clarabel
solver updated in place with each iteration's values.

The plan returned is the rollout of the last accepted controls: its dynamics hold exactly;
the cost reported is the nonlinear problem's. A failed or inaccurate subproblem is never
linearized around: the last good iterate is kept, or with none the shared fallback is
returned (previous plan shifted, or braking), as planner_nlp does.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from nearlimit.car import CarGeometry
from nearlimit.corridor import ROAD_MARGIN, corridor_inset, road_corridor
from nearlimit.cost import MpcWeights
from nearlimit.fallback import fallback_plan
from nearlimit.horizon import (
    STAGE_SPEED_FACTOR,
    HorizonConfig,
    stage_speed_bounds,
    stage_speed_profile,
)
from nearlimit.models import model_state
from nearlimit.passing_line import request_offsets
from nearlimit.planning import Plan, PlanRequest
from nearlimit.stage_obstacles import stage_parabolas
from planner_convex.linearize import (
    CONVEX_MODELS,
    parabola_planes,
    reference_lines,
    rollout,
    step_jacobians,
)
from planner_convex.subproblem import ClarabelSettings, ConvexSubproblem

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class ScpSettings:
    """SCP settings. Measured on 120 recorded requests (README "planner_convex"): trust
    weight 1 / 0.1 / 0.01 with 2 iterations gave a median cost gap to the converged NLP of
    8.8 % / 0.88 % / 0.25 %; 3 iterations with 0.01: 0.07 % at 1.5x the time. In closed
    loop on paper-obstacles (Stanley, per-stage bounds) 0.01 and 0.1 hit the obstacle in
    the 135 deg turn, 0.02, 0.03 and 0.05 cleared it by 0.97 / 0.90 / 0.46 m: the default
    is 0.03."""

    max_iterations: int = 2
    tolerance: float = 1e-3  # m/s^2, stop when the controls change less than this
    trust_weight: float = 0.03  # rho of the proximal term
    obstacle_slots: int = 4
    obstacle_window: float = 15.0  # m, as planner_nlp
    stage_speed_bounds: bool = True  # per-stage v_max from the path's curvature, as planner_nlp
    stage_speed_factor: float = STAGE_SPEED_FACTOR  # share of sqrt(a_lat / kappa) they allow
    weights: MpcWeights = field(default_factory=MpcWeights)  # eq. (13), as planner_nlp
    car: CarGeometry = field(default_factory=CarGeometry)  # its half width sets the corridor
    road_margin: float = ROAD_MARGIN  # m, the CoG corridor keeps this beyond the car's half width
    fallback_deceleration: float = 6.0  # m/s^2
    solver: ClarabelSettings = field(default_factory=ClarabelSettings)  # the subproblems'


class ScpPlanner:
    """Sequential convex programming planner (module docstring); ``model``:
    "double-integrator" (eq. 7) or "point-mass"."""

    def __init__(
        self,
        gamma: float,
        horizon: HorizonConfig | None = None,
        settings: ScpSettings | None = None,
        name: str = "scp",
        model: str = "double-integrator",
    ):
        if model not in CONVEX_MODELS:
            raise ValueError(f"unknown model {model!r}: one of {', '.join(CONVEX_MODELS)}")
        self.model = model
        self._model = CONVEX_MODELS[model]
        self._index = self._model.indices
        self.gamma = float(gamma)
        self.horizon = horizon or HorizonConfig()
        self.settings = settings or ScpSettings()
        self.name = name
        self.steps = round(self.horizon.horizon / self.horizon.step)
        self.subproblem = ConvexSubproblem(
            self.steps,
            self.settings.weights,
            self.settings.trust_weight,
            self.settings.obstacle_slots,
            self.settings.solver,
            self._model,
        )
        self._previous: Plan | None = None

    def reset(self) -> None:
        self._previous = None

    def forget_solver_memory(self) -> None:
        """:meth:`reset`, and the persistent Clarabel solver too (updated in place from solve
        to solve, it keeps the equilibration of the first problem it solved): the next run
        plans as a planner just built would (a sweep reuses planners). The compiled
        subproblem stays."""
        self.reset()
        self.subproblem.forget_solver()

    def snapshot(self) -> Plan | None:
        """What the next solve starts from (:class:`nearlimit.planning.WarmStartedPlanner`)."""
        return self._previous

    def restore(self, snapshot: Plan | None) -> None:
        """Start the next solve from a :meth:`snapshot`."""
        self._previous = snapshot

    def _initial_controls(self, request: PlanRequest) -> np.ndarray:
        previous = self._previous
        if previous is not None and previous.success and previous.controls.shape == (self.steps, 2):
            shift = (request.time - previous.t[0]) / request.step
            if 0 <= shift < self.steps / 2:
                index = np.clip(np.arange(self.steps) + shift, 0, self.steps - 1)
                return np.column_stack(
                    [
                        np.interp(index, np.arange(self.steps), previous.controls[:, i])
                        for i in range(2)
                    ]
                )
        return np.zeros((self.steps, 2))

    def _linearization(self, request, states, controls, coefficients, mask) -> dict:
        """The subproblem's parameters that depend on the linearization point (states
        (K+1, n), controls (K, 2), the stages' parabolas ``coefficients`` / ``mask``)."""
        model, index = self._model, self._index
        A, B, c = step_jacobians(states, controls, request.step, self.gamma, model)
        ax, bx, ay, by = reference_lines(request, states[1:, index.s])
        g0, gx, gy = parabola_planes(coefficients, mask, states[1:, index.x], states[1:, index.y])
        normals, lower, upper = road_corridor(
            request, states[1:, index.s], self.road_inset, states[1:, [index.x, index.y]]
        )
        shift = self._passing_shift(request, states, coefficients, mask)
        ax, ay = ax + shift[:, 0], ay + shift[:, 1]
        rows, cols = np.array(model.state_entries).T
        control_rows, control_cols = np.array(model.control_entries).T
        return {
            "first": A[0] @ states[0] + c[0],
            "jacobian": A[1:, rows, cols],
            "control_gain": B[:, control_rows, control_cols],
            "offset": c[1:],
            "ax": ax, "bx": bx, "ay": ay, "by": by,
            "g0": g0, "gx": gx, "gy": gy,
            "x_bar": states[1:], "u_bar": controls,
            "road_nx": normals[:, 0], "road_ny": normals[:, 1],
            "road_lo": lower, "road_hi": upper,
        }  # fmt: skip

    def _passing_shift(
        self,
        request: PlanRequest,
        states: np.ndarray,
        coefficients: np.ndarray,
        mask: np.ndarray,
    ) -> np.ndarray:
        """(K, 2) m: where the passing line (:mod:`nearlimit.passing_line`) moves each stage's
        reference point p(sigma_k) of eq. (13), at the stages' arc lengths in ``states``
        (K+1, n), from the stages' parabolas ``coefficients`` (K, slots, 6) and ``mask``."""
        sigma = states[1:, self._index.s]
        if not request.passing_line or not request.obstacles:
            return np.zeros((len(sigma), 2))
        normals, lower, upper = road_corridor(request, sigma, self.road_inset)
        offsets = request_offsets(request, coefficients, mask, sigma, normals, lower, upper)
        return normals * offsets[:, None]

    @property
    def road_inset(self) -> float:
        """m, how far inside the road's edges the centre of gravity is kept."""
        return corridor_inset(self.settings.car.half_width, self.settings.road_margin)

    def road_slack(self, request: PlanRequest, states: np.ndarray) -> np.ndarray:
        """(K,) m: how far each stage's centre of gravity is beyond the corridor, linearized
        at the stage's own closest reference point (exact to first order)."""
        index = self._index
        position = states[1:, [index.x, index.y]]
        normals, lower, upper = road_corridor(
            request, states[1:, index.s], self.road_inset, position
        )
        across = np.sum(normals * position, axis=1)
        return np.maximum(np.maximum(across - upper, lower - across), 0.0)

    def speed_targets(
        self, request: PlanRequest, states: np.ndarray, profile: np.ndarray | None
    ) -> np.ndarray:
        """v_max per stage (K,), m/s: the request's one value, or per-stage bounds from the
        rollout's arc lengths with ``stage_speed_bounds`` (as planner_nlp); ``profile`` is the
        request's :func:`nearlimit.horizon.stage_speed_profile`, computed once per plan."""
        if not self.settings.stage_speed_bounds:
            return stage_speed_bounds(request, None)
        return stage_speed_bounds(request, states[:, self._index.s], profile=profile)

    def nonlinear_cost(
        self, request: PlanRequest, states, controls, coefficients, mask, speed_target
    ) -> dict[str, float]:
        """Cost terms of the nonlinear problem (the one planner_nlp solves) for a rollout;
        ``speed_target`` (K,) m/s is v_max per stage."""
        w = self.settings.weights
        w_v, w_x, w_y, w_o, w_u = w.speed, w.x, w.y, w.obstacle, w.control
        nxt, index = states[1:], self._index
        px, py = request.reference(nxt[:, index.s])
        shift = self._passing_shift(request, states, coefficients, mask)
        px, py = px + shift[:, 0], py + shift[:, 1]
        c0, c1, c2, c3, c4, c5 = np.moveaxis(coefficients, -1, 0)
        X, Y = nxt[:, index.x][:, None], nxt[:, index.y][:, None]
        values = mask * (c0 + c1 * X + c2 * Y + c3 * X * X + c4 * X * Y + c5 * Y * Y)
        slack = np.maximum(np.max(values, axis=1, initial=0.0), 0.0)
        return {
            "speed": float(w_v * np.sum((speed_target - nxt[:, index.speed]) ** 2)),
            "x": float(w_x * np.sum((nxt[:, index.x] - px) ** 2)),
            "y": float(w_y * np.sum((nxt[:, index.y] - py) ** 2)),
            "obstacle": float(w_o * np.sum(slack**2)),
            "road": float(w.road * np.sum(self.road_slack(request, states) ** 2)),
            "overspeed": float(
                w.overspeed * np.sum(np.maximum(nxt[:, index.speed] - speed_target, 0.0) ** 2)
            ),
            "control": float(w_u * np.sum(controls**2)),
        }

    def plan(self, request: PlanRequest) -> Plan:
        """Solve for ``request``; never raises on a solver failure."""
        start = time.perf_counter()
        if request.steps != self.steps:
            raise ValueError(
                f"plan request has {request.steps} steps; {self.name} was built for {self.steps}"
            )
        if not np.all(np.isfinite(request.state)):
            return self._fail(request, "invalid request", "state is not finite", start)
        env, model, index = request.envelope, self._model, self._index
        x0 = model_state(request.state, self.model)
        polygon_matrix, polygon_rhs = env.padded_polygon()
        fixed = {
            "inv_axes": np.tile([1.0 / env.alpha, 1.0 / env.beta], (self.steps, 1)),
            "poly_a": polygon_matrix,
            "poly_b": polygon_rhs,
            "a_min": np.array(request.a_min),
            "a_max": np.array(request.a_max),
        }
        controls = np.clip(
            self._initial_controls(request), [request.a_min, -np.inf], [request.a_max, np.inf]
        )
        states = rollout(x0, controls, request.step, self.gamma, model)
        profile = (
            stage_speed_profile(request, speed_factor=self.settings.stage_speed_factor)
            if self.settings.stage_speed_bounds
            else None
        )
        accepted, iterations, solver_time, status = False, 0, 0.0, "not solved"
        for iterations in range(1, self.settings.max_iterations + 1):  # noqa: B007 - reported
            coefficients, mask = stage_parabolas(
                request,
                states[:, index.s],
                self.settings.obstacle_slots,
                self.settings.obstacle_window,
            )
            values = self._linearization(request, states, controls, coefficients, mask)
            values.update(fixed, v_max=self.speed_targets(request, states, profile))
            solution = self.subproblem.solve(values)
            status = solution.status
            solver_time += solution.solve_time_s
            if not solution.solved:
                break  # never linearize around a failed or inaccurate iterate
            change = float(np.max(np.abs(solution.controls - controls)))
            controls, accepted = solution.controls, True
            aimed_at = values["v_max"]  # the speed targets of the last accepted subproblem
            states = rollout(x0, controls, request.step, self.gamma, model)
            if change < self.settings.tolerance:
                break
        if not accepted:
            return self._fail(
                request, str(status), f"SCP subproblem not solved: {status}", start, iterations
            )
        coefficients, mask = stage_parabolas(
            request, states[:, index.s], self.settings.obstacle_slots, self.settings.obstacle_window
        )
        speed_target = self.speed_targets(request, states, profile)
        terms = self.nonlinear_cost(request, states, controls, coefficients, mask, speed_target)
        margins = env.margins(controls, request.v0)
        plan = Plan(
            t=request.time + request.step * np.arange(self.steps + 1),
            xy=states[:, [index.x, index.y]],
            heading=states[:, index.heading],
            speed=states[:, index.speed],
            accel=controls[:, 0],
            sigma=states[:, index.s],
            states=states,
            controls=controls,
            model=self.model,
            success=True,
            status=str(status),
            cost=float(sum(terms.values())),
            cost_terms=terms,
            iterations=iterations,
            solve_time_s=time.perf_counter() - start,
            solver_time_s=solver_time,
            max_violation=float(max(-margins.min(), 0.0)),
            s0=request.s0,
            speed_target=aimed_at,
        )
        self._previous = plan
        return plan

    def _fail(
        self, request: PlanRequest, status: str, message: str, start: float, iterations: int = 0
    ) -> Plan:
        logger.info("%s at t = %.2f s: %s", self.name, request.time, message)
        self._previous = fallback_plan(
            self._previous,
            request,
            self.settings.fallback_deceleration,
            self.model,
            status,
            message,
            time.perf_counter() - start,
            iterations,
        )
        return self._previous
