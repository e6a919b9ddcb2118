"""``NlpPlanner``: the paper's MPC solved by IPOPT (converged) or a capped SQP (real time).

The NLP (:mod:`planner_nlp.problem`) is built once per planner and solved many times with
new parameters: IPOPT solves the whole NLP, the real-time SQP the same problem one stage at
a time (:mod:`planner_nlp.stage`, compiled once and cached, :mod:`planner_nlp.compiled`).
Both evaluate their plans, cost terms and constraint violations with the per-stage
functions, each stage on the reference piece holding its arc length: the whole NLP's values. Each solve is warm-started from the previous solution shifted by the time
elapsed since it (primal and dual, interpolated along the stages); after a failure the warm
start is dropped so that one bad solve does not poison the next. A failed solve never
raises: the planner returns the previous plan shifted, or a braking plan when there is none
(:mod:`nearlimit.fallback`), marked ``success=False, fallback=True``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Literal

import casadi as ca
import numpy as np

from nearlimit.car import CarGeometry
from nearlimit.corridor import ROAD_MARGIN, corridor_inset
from nearlimit.cost import MpcWeights
from nearlimit.fallback import fallback_plan
from nearlimit.horizon import STAGE_SPEED_FACTOR, HorizonConfig, stage_speed_bounds
from nearlimit.models import DIU, KB, KBU, MODEL_INDICES, model_state
from nearlimit.planning import Plan, PlanRequest
from planner_nlp.compiled import compiled
from planner_nlp.problem import (
    RESIDUALS,
    ROAD_ROWS,
    SLACKS,
    Model,
    build_problem,
    make_layout,
    pack_parameters,
    stage_data,
)
from planner_nlp.sqp import Buffered, GaussNewtonSqp
from planner_nlp.stage import StageParameters, build_stage_functions, constants

logger = logging.getLogger(__name__)

Mode = Literal["realtime", "converged"]
REALTIME_ITERATIONS = {"double-integrator": 5, "kinematic-bicycle": 6, "point-mass": 5}  # the
# paper's section V; the point mass as its double integrator
MODEL_TAGS = {"double-integrator": "di", "kinematic-bicycle": "kb", "point-mass": "pm"}
PLANNER_NAMES = {  # the default name is "{stem}-{mode}"
    "double-integrator": "nlp",
    "kinematic-bicycle": "kinematic",
    "point-mass": "nlp-point-mass",
}
QP_REGULARIZATION = 1e-6  # the real-time SQP's diagonal Hessian term (planner_nlp.sqp)
_QP_OPTIONS = {
    "qrqp": {
        "print_iter": False,
        "print_header": False,
        "print_info": False,
        "error_on_fail": False,
    },
    "qpoases": {"printLevel": "none", "error_on_fail": False, "sparse": True},
    "osqp": {
        "osqp": {"verbose": False, "eps_abs": 1e-6, "eps_rel": 1e-6},
        "warm_start_primal": True,
        "error_on_fail": False,
    },
    "proxqp": {"error_on_fail": False},
    "daqp": {"error_on_fail": False},
    "highs": {"error_on_fail": False, "highs": {"output_flag": False}},
}


@dataclass(frozen=True)
class NlpSettings:
    """How the planner solves (defaults: the paper's iteration caps, our tolerances)."""

    max_iterations: int | None = None  # SQP iterations in real-time mode (None: 5 DI / 6 bicycle)
    # QP solver of the real-time SQP, a CasADi conic plugin: DAQP, chosen by measurement
    # (README "planner_nlp"); qpOASES when DAQP fails
    qp_solver: str = "daqp"
    backup_qp_solvers: tuple[str, ...] = ("qpoases",)  # tried in turn when a QP fails
    sqp_tolerance: float = 1e-6  # real-time SQP stops early below this step (infinity norm)
    ipopt_tolerance: float = 1e-8
    ipopt_max_iterations: int = 300
    accept_violation: float = 1e-2  # largest constraint violation of a real-time plan accepted
    obstacle_slots: int = 4
    obstacle_window: float = 15.0  # m, a stage sees obstacles within this arc length of it
    stage_speed_bounds: bool = True  # per-stage v_max from the path's curvature (beyond the paper)
    stage_speed_factor: float = STAGE_SPEED_FACTOR  # share of sqrt(a_lat / kappa) the targets allow
    lateral_steer_bound: bool = True  # bicycle: v_k^2 tan(delta_k) / L <= beta at the first
    # guess's speeds or the stage targets, the lower (beyond the paper: without it the bicycle
    # plans swerves the car cannot drive)
    car: CarGeometry = field(default_factory=CarGeometry)  # the bicycle's l_f, l_r, steering limit
    road_margin: float = ROAD_MARGIN  # m, the CoG corridor keeps this beyond the car's half width
    fallback_deceleration: float = 6.0  # m/s^2, braking plan when nothing else is left
    weights: MpcWeights = field(default_factory=MpcWeights)


def _within_envelope(env, u: np.ndarray) -> np.ndarray:
    """Accelerations (K, 2) [u_x, u_y] m/s^2, each scaled toward zero until it is inside the
    ellipse and the polygon (the origin is inside both)."""
    ellipse = (u[:, 0] / env.alpha) ** 2 + (u[:, 1] / env.beta) ** 2
    u = u / np.sqrt(np.maximum(ellipse, 1.0))[:, None]
    load = u @ env.polygon_matrix.T
    rhs = np.broadcast_to(env.polygon_rhs, load.shape)
    ratio = np.divide(rhs, load, out=np.ones_like(load), where=load > rhs)
    return u * np.min(ratio, axis=1)[:, None]


def _interp_rows(rows: np.ndarray, shift: float) -> np.ndarray:
    """Rows (n, m) resampled at index + shift >= 0 (linear, held at the last row)."""
    n = rows.shape[0]
    index = np.minimum(np.arange(n) + shift, n - 1)
    below = np.minimum(index.astype(int), n - 2) if n > 1 else np.zeros(n, dtype=int)
    fraction = (index - below)[:, None]
    return rows[below] + fraction * (rows[np.minimum(below + 1, n - 1)] - rows[below])


class NlpPlanner:
    """The exact nonlinear MPC (paper section IV), or its kinematic-bicycle baseline (section V).

    ``model``: "double-integrator" (eq. 7), "point-mass" (the double integrator in its
    velocity frame, :func:`nearlimit.models.point_mass`) or "kinematic-bicycle"; ``mode``:
    "realtime" (SQP with
    qpOASES by default, capped iterations) or "converged" (IPOPT to tolerance). ``horizon`` must match the
    HorizonConfig that prepares the requests (steps, reference pieces and order).
    """

    def __init__(
        self,
        model: Model = "double-integrator",
        mode: Mode = "realtime",
        *,
        gamma: float,
        horizon: HorizonConfig | None = None,
        settings: NlpSettings | None = None,
        name: str | None = None,
    ):
        if model not in REALTIME_ITERATIONS:
            raise ValueError(f"unknown model {model!r}: one of {', '.join(REALTIME_ITERATIONS)}")
        if mode not in ("realtime", "converged"):
            raise ValueError(f"unknown mode {mode!r}: 'realtime' or 'converged'")
        self.model: Model = model
        self.mode: Mode = mode
        self.horizon = horizon or HorizonConfig()
        self.settings = settings or NlpSettings()
        self.gamma = float(gamma)
        self.name = name or f"{PLANNER_NAMES[model]}-{mode}"
        steps = round(self.horizon.horizon / self.horizon.step)
        pieces, order = (
            (1, self.horizon.fit_order)
            if self.horizon.reference == "poly"
            else (self.horizon.spline_pieces, 3)
        )
        settings = self.settings
        self.layout = make_layout(model, steps, pieces, order, settings.obstacle_slots)
        functions = compiled(
            f"nlp_{MODEL_TAGS[model]}_k{steps}_o{order}_s{settings.obstacle_slots}",
            build_stage_functions(model, self.layout).all(),
        )
        stage_constants = constants(
            self.horizon.step, self.gamma, settings.car, settings.weights, QP_REGULARIZATION
        )
        self._rollout = Buffered(functions["rollout"])
        self._values = Buffered(
            functions["values"], {"x0": self._rollout.arrays["x0"], "w": self._rollout.arrays["w"]}
        )
        self._rollout.arrays["c"][:] = stage_constants
        self._values.arrays["c"][:] = stage_constants
        self.iterations_cap = settings.max_iterations or REALTIME_ITERATIONS[model]
        if mode == "converged":
            nlp = build_problem(
                model,
                steps,
                self.horizon.step,
                self.gamma,
                settings.weights,
                pieces,
                order,
                settings.obstacle_slots,
                settings.car,
            )[0]
            options = {
                "print_time": False,
                "ipopt.print_level": 0,
                "ipopt.sb": "yes",
                "ipopt.tol": settings.ipopt_tolerance,
                "ipopt.max_iter": settings.ipopt_max_iterations,
            }
            self._solver = ca.nlpsol("mpc", "ipopt", nlp, options)
            # IPOPT's warm-start mode needs multipliers; a cold start uses its defaults.
            warm_options = {**options, "ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-4}
            self._warm_solver = ca.nlpsol("mpc_warm", "ipopt", nlp, warm_options)
        else:
            solvers = tuple(
                (name, _QP_OPTIONS.get(name, {"error_on_fail": False}))
                for name in (settings.qp_solver, *settings.backup_qp_solvers)
            )
            self._sqp = GaussNewtonSqp(functions, stage_constants, self.layout, solvers)
        self._lbg, self._ubg = self._constraint_bounds()
        self._previous: Plan | None = None
        self._warm: dict | None = None

    def _constraint_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        layout = self.layout
        lower, upper = [], []
        for name, rows in layout.g_blocks:
            if name == "envelope":
                lower.append(np.full(rows * layout.steps, -np.inf))
                # the ellipse's row (<= 1), then the polygon's and the standstill row (<= 0)
                upper.append(np.tile(np.where(np.arange(rows) == 0, 1.0, 0.0), layout.steps))
            else:
                lower.append(np.zeros(rows * layout.steps))
                upper.append(np.full(rows * layout.steps, np.inf))
        return np.concatenate(lower), np.concatenate(upper)

    def _variable_bounds(
        self, request: PlanRequest, speeds: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Bounds on w. ``speeds`` (K,) m/s, the bicycle's predicted speed at each stage, bound
        its steering with ``lateral_steer_bound``: v_k^2 tan(delta_k) / L <= beta."""
        layout = self.layout
        u_lo = np.full((layout.steps, layout.nu), -np.inf)
        u_hi = np.full((layout.steps, layout.nu), np.inf)
        a_min, a_max = request.a_min, request.a_max
        u_lo[:, DIU.UX], u_hi[:, DIU.UX] = a_min, a_max  # the point mass's a_t, the bicycle's a
        if self.model == "kinematic-bicycle":
            steer = np.full(layout.steps, self.settings.car.max_steer)
            if self.settings.lateral_steer_bound and speeds is not None:
                wheelbase = self.settings.car.wheelbase
                lateral = wheelbase * request.envelope.beta / np.maximum(speeds, 1.0) ** 2
                steer = np.minimum(steer, np.arctan(lateral))
            u_lo[:, KBU.DELTA], u_hi[:, KBU.DELTA] = -steer, steer
        sl_lo = np.zeros((layout.steps, len(SLACKS)))
        sl_hi = np.full((layout.steps, len(SLACKS)), np.inf)
        return layout.join_w(u_lo, sl_lo), layout.join_w(u_hi, sl_hi)

    def reset(self) -> None:
        """Forget the previous plan and the warm start."""
        self._previous = None
        self._warm = None

    def forget_solver_memory(self) -> None:
        """:meth:`reset`, and the QP solvers' memory too (the active set qpOASES hot-starts
        from): the next run plans as a planner just built would (a sweep reuses planners)."""
        self.reset()
        if self.mode == "realtime":
            self._sqp.forget_memory()

    def snapshot(self) -> tuple:
        """What the next solve starts from (:class:`nearlimit.planning.WarmStartedPlanner`)."""
        return self._previous, self._warm

    def restore(self, snapshot: tuple) -> None:
        """Start the next solve from a :meth:`snapshot`."""
        self._previous, self._warm = snapshot

    # ------------------------------------------------------------------ evaluation
    def _states(self, x0: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The states (K+1, nx) that x0 and w give (eq. 11b)."""
        self._rollout.arrays["x0"][:] = x0
        self._rollout.arrays["w"][:] = w
        self._rollout()
        return self._rollout.arrays["states"].reshape(self.layout.steps + 1, -1).copy()

    def _evaluate(
        self, x0: np.ndarray, w: np.ndarray, parameters: StageParameters
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(states (K+1, nx), residuals (K, n_r), g) at w, each stage on the reference piece
        holding its arc length: the whole NLP's values at w."""
        states = self._states(x0, w)
        parameters.select(states)
        self._values.arrays["P"][:] = parameters.matrix.ravel()
        self._values()
        residuals = self._values.arrays["residuals"].reshape(self.layout.steps, -1).copy()
        return states, residuals, self._values.arrays["g"].copy()

    def _cost_terms(self, residuals: np.ndarray) -> dict[str, float]:
        """The named cost terms, sums of the squared residuals (K, n_r) of each (the last,
        ``control``, has nu residuals per stage)."""
        squares = np.einsum("ki,ki->i", residuals, residuals).tolist()
        last = len(RESIDUALS) - 1
        terms = dict(zip(RESIDUALS[:last], squares[:last], strict=True))
        return {**terms, "control": sum(squares[last:])}

    # ------------------------------------------------------------------ initial guesses
    def _slacks_for(
        self, x0: np.ndarray, controls: np.ndarray, parameters: StageParameters
    ) -> np.ndarray:
        """The smallest slacks that satisfy eq. (14d) and the road corridor for these
        controls, (K, 2): at zero slack the obstacle rows of g are -mask p_o (per stage and
        slot) and the road rows minus the corridor's excess."""
        layout = self.layout
        # g does not depend on the reference: the stages' pieces stay as they are.
        self._rollout.arrays["x0"][:] = x0
        zero_slacks = np.zeros((layout.steps, len(SLACKS)))
        self._rollout.arrays["w"][:] = layout.join_w(controls, zero_slacks)
        self._values.arrays["P"][:] = parameters.matrix.ravel()
        self._values()
        g = self._values.arrays["g"]
        start = layout.steps * layout.n_env
        obstacle = g[start : start + layout.steps * layout.slots].reshape(
            layout.steps, layout.slots
        )
        road = g[start + layout.steps * layout.slots :].reshape(layout.steps, ROAD_ROWS)
        return np.column_stack(
            [
                np.maximum(np.max(-obstacle, axis=1, initial=0.0), 0.0),
                np.maximum(np.max(-road, axis=1, initial=0.0), 0.0),
            ]
        )

    def _shifted_guess(self, request: PlanRequest) -> dict | None:
        """The previous solution shifted to the new request's time (primal, and dual for IPOPT)."""
        warm = self._warm
        if warm is None:
            return None
        shift = (request.time - warm["time"]) / request.step
        if not 0 <= shift < self.layout.steps / 2:
            return None
        controls, slacks = self.layout.split_w(warm["w"])
        w = self.layout.join_w(_interp_rows(controls, shift), _interp_rows(slacks, shift))
        if self.mode == "realtime":
            # Multipliers carry over between the iterations of one real-time solve, not across
            # solves: interpolated multipliers misled qpOASES' active-set hot start (measured).
            return {"x0": w}
        lam_controls, lam_slacks = self.layout.split_w(warm["lam_x"])
        lam_x = self.layout.join_w(
            _interp_rows(lam_controls, shift), _interp_rows(lam_slacks, shift)
        )
        lam_g_blocks, offset = [], 0
        for _, rows in self.layout.g_blocks:
            block = warm["lam_g"][offset : offset + rows * self.layout.steps].reshape(
                self.layout.steps, rows
            )
            lam_g_blocks.append(_interp_rows(block, shift).ravel() if rows else block.ravel())
            offset += rows * self.layout.steps
        return {"x0": w, "lam_x0": lam_x, "lam_g0": np.concatenate(lam_g_blocks)}

    # ------------------------------------------------------------------ solve
    def plan(self, request: PlanRequest) -> Plan:
        """Solve for ``request``; never raises on a solver failure (see module docstring)."""
        start = time.perf_counter()
        if request.steps != self.layout.steps or abs(request.step - self.horizon.step) > 1e-12:
            raise ValueError(
                f"plan request has {request.steps} steps of {request.step} s; {self.name} was built for {self.layout.steps} of {self.horizon.step} s"
            )
        if not np.all(np.isfinite(request.state)):
            return self._fail(request, "invalid request", "state is not finite", start)
        settings, layout = self.settings, self.layout
        x0 = model_state(request.state, self.model)
        shifted = self._shifted_guess(request)
        zero_controls = np.zeros((layout.steps, layout.nu))
        guess_w = shifted["x0"] if shifted else layout.join_w(zero_controls, 0 * zero_controls)
        guess_states = self._states(x0, guess_w)
        index = MODEL_INDICES[self.model]
        s_index = index.s
        road = bool(np.isfinite(request.road_half_width))
        v_max = None
        # The guess's states depend on x0 and its controls only, not on the obstacle or speed
        # parameters below (the rollout guess gets its slacks once they are known).
        if request.obstacles or settings.stage_speed_bounds or road:
            sigma = guess_states[:, s_index]
            v_max = stage_speed_bounds(
                request,
                sigma if settings.stage_speed_bounds else None,
                speed_factor=settings.stage_speed_factor,
            )
            data = stage_data(
                request,
                layout,
                self.model,
                sigma,
                settings.obstacle_window,
                v_max,
                corridor_inset(settings.car.half_width, settings.road_margin),
                guess_states[:, :2],
            )
        else:
            data = stage_data(request, layout, self.model)
        parameters = StageParameters(layout, data, request, s_index)
        guess = shifted or {
            "x0": layout.join_w(zero_controls, self._slacks_for(x0, zero_controls, parameters))
        }
        lbx, ubx = self._variable_bounds(request)
        if self.model == "kinematic-bicycle" and settings.lateral_steer_bound:
            # The speed each control acts at: the guess's, or the stage's target when lower
            # (a guess coasting into a tight curve would otherwise forbid the steering it needs).
            targets = np.concatenate([[request.v0], data.v_max[:-1]])
            speeds = np.minimum(guess_states[:-1, KB.V], targets)
            lbx, ubx = self._variable_bounds(request, speeds)
        try:
            if self.mode == "converged":
                solver = self._warm_solver if shifted else self._solver
                call_start = time.perf_counter()
                solution = solver(
                    p=pack_parameters(request, data),
                    lbx=lbx,
                    ubx=ubx,
                    lbg=self._lbg,
                    ubg=self._ubg,
                    **guess,
                )
                call_time = time.perf_counter() - call_start
                stats = solver.stats()
                w = np.asarray(solution["x"]).ravel()
                lam_x, lam_g = (
                    np.asarray(solution["lam_x"]).ravel(),
                    np.asarray(solution["lam_g"]).ravel(),
                )
                status, iterations = (
                    str(stats.get("return_status", "unknown")),
                    int(stats.get("iter_count", 0)),
                )
                solved, solver_time = (
                    bool(stats.get("success", False)),
                    call_time,
                )
            else:
                result = self._sqp.solve(
                    guess["x0"],
                    x0,
                    parameters,
                    lbx,
                    ubx,
                    self._lbg,
                    self._ubg,
                    max_iterations=self.iterations_cap,
                    tolerance=self.settings.sqp_tolerance,
                )
                w, lam_x, lam_g = result.w, result.lam_x, result.lam_g
                status, iterations, solver_time = result.status, result.iterations, result.qp_time_s
                solved = result.status != "qp_failed"
        except RuntimeError as err:  # CasADi raises on evaluation errors (NaN in a function)
            return self._fail(request, "solver error", str(err).splitlines()[0], start)
        if not np.all(np.isfinite(w)):
            return self._fail(request, status, "solver returned non-finite values", start)
        if self.mode == "realtime":
            w = self._project(request, x0, w, parameters)
        states, residuals, g = self._evaluate(x0, w, parameters)
        violation = self._violation(w, g, lbx, ubx)
        if self.mode == "realtime":
            solved = solved and violation <= settings.accept_violation
        if not solved:
            return self._fail(
                request,
                status,
                f"solve not accepted: {status}, max violation {violation:.2e}",
                start,
                iterations,
            )
        self._warm = {
            "w": w,
            "lam_x": lam_x,
            "lam_g": lam_g,
            "time": request.time,
            "s0": request.s0,
        }
        terms = self._cost_terms(residuals)
        message = (
            f"{data.dropped} obstacles beyond the {settings.obstacle_slots} slots were ignored"
            if data.dropped
            else ""
        )
        if data.dropped:
            logger.warning("%s: %s", self.name, message)
        controls, _ = layout.split_w(w)
        plan = Plan(
            t=request.time + request.step * np.arange(layout.steps + 1),
            xy=states[:, :2],
            heading=states[:, index.heading],
            speed=states[:, index.speed],
            accel=controls[:, index.accel],
            sigma=states[:, s_index],
            states=states,
            controls=controls,
            model=self.model,
            success=True,
            status=status,
            cost=float(sum(terms.values())),
            cost_terms=terms,
            iterations=iterations,
            solve_time_s=time.perf_counter() - start,
            solver_time_s=float(solver_time),
            max_violation=violation,
            message=message,
            s0=request.s0,
            speed_target=data.v_max,
        )
        self._previous = plan
        return plan

    def _project(
        self, request: PlanRequest, x0: np.ndarray, w: np.ndarray, parameters: StageParameters
    ) -> np.ndarray:
        """Controls pulled into the envelope, obstacle slacks recomputed (real-time mode).

        Full Gauss-Newton steps on a linearized ellipse can overshoot it by a little; scaling
        each control toward zero (inside every constraint, since the origin is) restores an
        exactly feasible plan, whose states single shooting recomputes consistently.
        """
        controls, _ = self.layout.split_w(w)
        controls = controls.copy()
        env = request.envelope
        # np.minimum / np.maximum rather than np.clip: the same values, a fraction of the
        # overhead on these 15-element arrays.
        u = controls
        u[:, DIU.UX] = np.minimum(np.maximum(u[:, DIU.UX], request.a_min), request.a_max)
        if self.model == "kinematic-bicycle":
            steer = self.settings.car.max_steer
            u[:, KBU.DELTA] = np.minimum(np.maximum(u[:, KBU.DELTA], -steer), steer)
            alone = np.column_stack([u[:, KBU.A], np.zeros(len(u))])  # a with no turning
            u[:, KBU.A] = _within_envelope(env, alone)[:, 0]
            u[:, KBU.DELTA] = self._steering_within(request, x0, u)
        else:
            u[:] = _within_envelope(env, u)
        return self.layout.join_w(controls, self._slacks_for(x0, controls, parameters))

    def _steering_within(self, request: PlanRequest, x0: np.ndarray, u: np.ndarray) -> np.ndarray:
        """(K,) rad: the bicycle's steering angles of ``u`` (K, 2), each capped where its
        normal acceleration (:func:`nearlimit.models.bicycle_acceleration`, at the stage's
        first speed) would leave the envelope with the stage's a."""
        env, car = request.envelope, self.settings.car
        accel, steering = u[:, KBU.A], u[:, KBU.DELTA]
        speeds = x0[KB.V] + request.step * np.concatenate([[0.0], np.cumsum(accel)])
        speed = np.abs(speeds[:-1])
        sign = np.where(steering < 0.0, -1.0, 1.0)
        room = env.beta * np.sqrt(np.maximum(1.0 - (accel / env.alpha) ** 2, 0.0))
        across = env.polygon_matrix[None, :, 1] * sign[:, None]
        left = env.polygon_rhs[None, :] - env.polygon_matrix[None, :, 0] * accel[:, None]
        rows = np.divide(left, across, out=np.full_like(left, np.inf), where=across > 0)
        room = np.maximum(np.minimum(room, rows.min(axis=1)), 0.0)
        sin_slip = np.minimum(room * car.cg_to_rear / np.maximum(speed, 1e-3) ** 2, 1.0)
        cap = np.arctan(np.tan(np.arcsin(sin_slip)) * car.wheelbase / car.cg_to_rear)
        return sign * np.minimum(np.abs(steering), cap)

    def _violation(self, w: np.ndarray, g: np.ndarray, lbx: np.ndarray, ubx: np.ndarray) -> float:
        """The largest violation of the constraints g at w and of the bounds on w."""
        over = np.concatenate([self._lbg - g, g - self._ubg, lbx - w, w - ubx])
        return float(np.max(over[np.isfinite(over)], initial=0.0))

    def _fail(
        self, request: PlanRequest, status: str, message: str, start: float, iterations: int = 0
    ) -> Plan:
        logger.info("%s at t = %.2f s: %s", self.name, request.time, message)
        self._warm = None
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
