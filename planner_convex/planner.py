"""``ScpPlanner``: the paper's MPC (double integrator) by sequential convex programming.

Each iteration linearizes around the current trajectory (the previous plan's controls
shifted, or coasting at the first call), which is always a rollout of the nonlinear Euler
dynamics from x(t0), so every linearization point is dynamically feasible: the heading terms
cos psi, sin psi and s_dot = sqrt(v_x^2 + v_y^2) of the dynamics, the reference p_X(s),
p_Y(s) in the tracking cost, the obstacle parabolas (conservative, see
:mod:`planner_convex.linearize`). Kept exactly, as convex constraints: the friction ellipse
(a second-order cone), the polygon, a_min <= u_x <= a_max, u_psi = gamma u_y (in the
dynamics). A proximal term ``trust_weight * (|x - x_bar|^2 + |u - u_bar|^2)`` acts as the
trust region. The SOCP is one CVXPY problem with Parameters, DPP (asserted), compiled on
the first solve and re-solved by Clarabel with new values.

The plan returned is the rollout of the last accepted controls: its dynamics hold exactly;
the cost reported is the nonlinear problem's. A failed or inaccurate subproblem is never
linearized around: the last good iterate is kept, or with none the shared fallback is
returned (previous plan shifted, or braking), as planner_nlp does.
"""

from __future__ import annotations

import logging
import time
import warnings
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from nearlimit.car import CarGeometry
from nearlimit.corridor import ROAD_MARGIN, corridor_inset, road_corridor
from nearlimit.cost import MpcWeights
from nearlimit.fallback import fallback_plan
from nearlimit.horizon import HorizonConfig, stage_speed_bounds, stage_speed_profile
from nearlimit.planning import DI, Plan, PlanRequest
from nearlimit.stage_obstacles import stage_parabolas
from planner_convex.linearize import euler_jacobians, parabola_planes, reference_lines, rollout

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
    stage_speed_factor: float = 0.95  # share of sqrt(a_lat / kappa) they allow, as planner_nlp
    weights: MpcWeights = field(default_factory=MpcWeights)  # eq. (13), as planner_nlp
    car: CarGeometry = field(default_factory=CarGeometry)  # its half width sets the corridor
    road_margin: float = ROAD_MARGIN  # m, the CoG corridor keeps this beyond the car's half width
    fallback_deceleration: float = 6.0  # m/s^2


class ScpPlanner:
    """Sequential convex programming planner (module docstring)."""

    model = "double-integrator"

    def __init__(
        self,
        gamma: float,
        horizon: HorizonConfig | None = None,
        settings: ScpSettings | None = None,
        name: str = "scp",
    ):
        self.gamma = float(gamma)
        self.horizon = horizon or HorizonConfig()
        self.settings = settings or ScpSettings()
        self.name = name
        self.steps = round(self.horizon.horizon / self.horizon.step)
        self._build()
        self._previous: Plan | None = None
        self._new_solver = True  # the next solve builds Clarabel's solver anew

    def _build(self) -> None:
        K, slots, s = self.steps, self.settings.obstacle_slots, self.settings
        w = s.weights
        w_v, w_x, w_y, w_o, w_u = w.speed, w.x, w.y, w.obstacle, w.control
        x = cp.Variable((K + 1, 7), name="x")
        u = cp.Variable((K, 2), name="u")
        o = cp.Variable(K, nonneg=True, name="o_tol")
        r = cp.Variable(K, nonneg=True, name="r_tol")  # road-corridor slack (nearlimit.corridor)
        p = {
            "x0": cp.Parameter(7),
            "A": [cp.Parameter((7, 7)) for _ in range(K)],
            "B": [cp.Parameter((7, 2)) for _ in range(K)],
            "c": [cp.Parameter(7) for _ in range(K)],
            "ax": cp.Parameter(K), "bx": cp.Parameter(K), "ay": cp.Parameter(K), "by": cp.Parameter(K),
            "v_max": cp.Parameter(K),
            "inv_axes": cp.Parameter((K, 2), nonneg=True),
            "poly_a": cp.Parameter((2, 2)), "poly_b": cp.Parameter(2),
            "a_min": cp.Parameter(), "a_max": cp.Parameter(),
            "g0": cp.Parameter((K, slots)), "gx": cp.Parameter((K, slots)), "gy": cp.Parameter((K, slots)),
            "x_bar": cp.Parameter((K + 1, 7)), "u_bar": cp.Parameter((K, 2)),
            "road_nx": cp.Parameter(K), "road_ny": cp.Parameter(K),
            "road_lo": cp.Parameter(K), "road_hi": cp.Parameter(K),
        }  # fmt: skip
        constraints = [x[0] == p["x0"]]
        constraints += [
            x[k + 1] == p["A"][k] @ x[k] + p["B"][k] @ u[k] + p["c"][k] for k in range(K)
        ]
        constraints += [
            cp.norm(cp.multiply(p["inv_axes"], u), 2, axis=1) <= 1
        ]  # friction ellipse, SOC
        constraints += [
            u @ p["poly_a"].T <= np.ones((K, 1)) @ cp.reshape(p["poly_b"], (1, 2), order="C")
        ]
        constraints += [u[:, 0] >= p["a_min"], u[:, 0] <= p["a_max"]]
        for j in range(slots):
            constraints.append(
                o
                >= p["g0"][:, j]
                + cp.multiply(p["gx"][:, j], x[1:, DI.X])
                + cp.multiply(p["gy"][:, j], x[1:, DI.Y])
            )
        across = cp.multiply(p["road_nx"], x[1:, DI.X]) + cp.multiply(p["road_ny"], x[1:, DI.Y])
        constraints += [across <= p["road_hi"] + r, across >= p["road_lo"] - r]
        sigma = x[1:, DI.S]
        cost = (
            w_v * cp.sum_squares(p["v_max"] - x[1:, DI.VX])
            + w_x * cp.sum_squares(x[1:, DI.X] - p["ax"] - cp.multiply(p["bx"], sigma))
            + w_y * cp.sum_squares(x[1:, DI.Y] - p["ay"] - cp.multiply(p["by"], sigma))
            + w_o * cp.sum_squares(o)
            + w.road * cp.sum_squares(r)
            + w_u * cp.sum_squares(u)
            + self.settings.trust_weight
            * (cp.sum_squares(x - p["x_bar"]) + cp.sum_squares(u - p["u_bar"]))
        )
        self.problem = cp.Problem(cp.Minimize(cost), constraints)
        if not self.problem.is_dpp():
            raise RuntimeError(
                "the SCP subproblem is not DPP: it would be recompiled at every solve"
            )
        self._x, self._u, self._o, self._p = x, u, o, p

    def reset(self) -> None:
        self._previous = None

    def forget_solver_memory(self) -> None:
        """:meth:`reset`, and CVXPY's cached Clarabel solver too (updated in place from solve
        to solve, it keeps the scaling of the first problem it solved): the next run plans as
        a planner just built would (a sweep reuses planners). The compiled problem stays."""
        self.reset()
        self._new_solver = True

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

    def _set_parameters(self, request, states, controls, coefficients, mask, env) -> None:
        p = self._p
        A, B, c = euler_jacobians(states, controls, request.step, self.gamma)
        for k in range(self.steps):
            p["A"][k].value, p["B"][k].value, p["c"][k].value = A[k], B[k], c[k]
        p["ax"].value, p["bx"].value, p["ay"].value, p["by"].value = reference_lines(
            request, states[1:, DI.S]
        )
        g0, gx, gy = parabola_planes(coefficients, mask, states[1:, DI.X], states[1:, DI.Y])
        p["g0"].value, p["gx"].value, p["gy"].value = g0, gx, gy
        p["x_bar"].value, p["u_bar"].value = states, controls
        normals, lower, upper = road_corridor(
            request, states[1:, DI.S], self.road_inset, states[1:, [DI.X, DI.Y]]
        )
        p["road_nx"].value, p["road_ny"].value = normals[:, 0], normals[:, 1]
        p["road_lo"].value, p["road_hi"].value = lower, upper

    @property
    def road_inset(self) -> float:
        """m, how far inside the road's edges the centre of gravity is kept."""
        return corridor_inset(self.settings.car, self.settings.road_margin)

    def road_slack(self, request: PlanRequest, states: np.ndarray) -> np.ndarray:
        """(K,) m: how far each stage's centre of gravity is beyond the corridor, linearized
        at the stage's own closest reference point (exact to first order)."""
        normals, lower, upper = road_corridor(
            request, states[1:, DI.S], self.road_inset, states[1:, [DI.X, DI.Y]]
        )
        across = np.sum(normals * states[1:, [DI.X, DI.Y]], axis=1)
        return np.maximum(np.maximum(across - upper, lower - across), 0.0)

    def speed_targets(
        self, request: PlanRequest, states: np.ndarray, profile: np.ndarray | None
    ) -> np.ndarray:
        """v_max per stage (K,), m/s: the request's one value, or per-stage bounds from the
        rollout's arc lengths with ``stage_speed_bounds`` (as planner_nlp); ``profile`` is the
        request's :func:`nearlimit.horizon.stage_speed_profile`, computed once per plan."""
        if not self.settings.stage_speed_bounds:
            return stage_speed_bounds(request, None)
        return stage_speed_bounds(request, states[:, DI.S], profile=profile)

    def nonlinear_cost(
        self, request: PlanRequest, states, controls, coefficients, mask, speed_target
    ) -> dict[str, float]:
        """Cost terms of the nonlinear problem (the one planner_nlp solves) for a rollout;
        ``speed_target`` (K,) m/s is v_max per stage."""
        w = self.settings.weights
        w_v, w_x, w_y, w_o, w_u = w.speed, w.x, w.y, w.obstacle, w.control
        nxt = states[1:]
        px, py = request.reference(nxt[:, DI.S])
        c0, c1, c2, c3, c4, c5 = np.moveaxis(coefficients, -1, 0)
        X, Y = nxt[:, DI.X][:, None], nxt[:, DI.Y][:, None]
        values = mask * (c0 + c1 * X + c2 * Y + c3 * X * X + c4 * X * Y + c5 * Y * Y)
        slack = np.maximum(np.max(values, axis=1, initial=0.0), 0.0)
        return {
            "speed": float(w_v * np.sum((speed_target - nxt[:, DI.VX]) ** 2)),
            "x": float(w_x * np.sum((nxt[:, DI.X] - px) ** 2)),
            "y": float(w_y * np.sum((nxt[:, DI.Y] - py) ** 2)),
            "obstacle": float(w_o * np.sum(slack**2)),
            "road": float(w.road * np.sum(self.road_slack(request, states) ** 2)),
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
        env = request.envelope
        p = self._p
        x0 = np.concatenate([request.state, [0.0]])
        p["x0"].value = x0
        p["inv_axes"].value = np.tile([1.0 / env.alpha, 1.0 / env.beta], (self.steps, 1))
        p["poly_a"].value, p["poly_b"].value = env.polygon_matrix, env.polygon_rhs
        p["a_min"].value, p["a_max"].value = request.a_min, request.a_max
        controls = np.clip(
            self._initial_controls(request), [request.a_min, -np.inf], [request.a_max, np.inf]
        )
        states = rollout(x0, controls, request.step, self.gamma)
        profile = (
            stage_speed_profile(request, speed_factor=self.settings.stage_speed_factor)
            if self.settings.stage_speed_bounds
            else None
        )
        accepted, iterations, solver_time, status = False, 0, 0.0, "not solved"
        for iterations in range(1, self.settings.max_iterations + 1):  # noqa: B007 - reported
            coefficients, mask = stage_parabolas(
                request,
                states[:, DI.S],
                self.settings.obstacle_slots,
                self.settings.obstacle_window,
            )
            self._set_parameters(request, states, controls, coefficients, mask, env)
            p["v_max"].value = self.speed_targets(request, states, profile)
            try:
                with warnings.catch_warnings():
                    # CVXPY warns on an inaccurate solution; the status check below handles it.
                    warnings.simplefilter("ignore", UserWarning)
                    self.problem.solve(solver=cp.CLARABEL, warm_start=not self._new_solver)
                self._new_solver = False
            except cp.error.SolverError as err:
                status = f"solver error: {err}"
                break
            status = self.problem.status
            solver_time += float(self.problem.solver_stats.solve_time or 0.0)
            if (
                status != cp.OPTIMAL
                or self._u.value is None
                or not np.all(np.isfinite(self._u.value))
            ):
                break  # never linearize around a failed or inaccurate iterate
            new_controls = np.array(self._u.value)
            change = float(np.max(np.abs(new_controls - controls)))
            controls, accepted = new_controls, True
            states = rollout(x0, controls, request.step, self.gamma)
            if change < self.settings.tolerance:
                break
        if not accepted:
            return self._fail(
                request, str(status), f"SCP subproblem not solved: {status}", start, iterations
            )
        coefficients, mask = stage_parabolas(
            request, states[:, DI.S], self.settings.obstacle_slots, self.settings.obstacle_window
        )
        speed_target = self.speed_targets(request, states, profile)
        terms = self.nonlinear_cost(request, states, controls, coefficients, mask, speed_target)
        margins = env.margins(controls, request.v0)
        plan = Plan(
            t=request.time + request.step * np.arange(self.steps + 1),
            xy=states[:, [DI.X, DI.Y]],
            heading=states[:, DI.PSI],
            speed=states[:, DI.VX],
            accel=controls[:, 0],
            sigma=states[:, DI.S],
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
            speed_target=np.array(p["v_max"].value),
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
