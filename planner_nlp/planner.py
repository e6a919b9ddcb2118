"""``NlpPlanner``: the paper's MPC solved by IPOPT (converged) or a capped SQP (real time).

The NLP (:mod:`planner_nlp.problem`) is built once per planner and solved many times with
new parameters. Each solve is warm-started from the previous solution shifted by the time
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

from nearlimit.fallback import braking_plan, shift_plan
from nearlimit.horizon import HorizonConfig
from nearlimit.models import DIU, KB, KBU, double_integrator, kinematic_bicycle
from nearlimit.planning import DI, Plan, PlanRequest
from planner_nlp.problem import SLACKS, Layout, Model, MpcWeights, build_problem, pack_parameters

logger = logging.getLogger(__name__)

Mode = Literal["realtime", "converged"]
REALTIME_ITERATIONS = {"double-integrator": 5, "kinematic-bicycle": 6}  # the paper's section V


@dataclass(frozen=True)
class NlpSettings:
    """How the planner solves (defaults: the paper's iteration caps, our tolerances)."""

    max_iterations: int | None = None  # SQP iterations in real-time mode (None: 5 DI / 6 bicycle)
    ipopt_tolerance: float = 1e-8
    ipopt_max_iterations: int = 300
    accept_violation: float = 1e-2  # largest constraint violation of a real-time plan accepted
    obstacle_slots: int = 4
    max_steer: float = 0.6  # rad, bicycle steering bound (sim.vehicle.VehicleParams.max_steer)
    cg_to_front: float = 1.156  # m, l_f (bicycle)
    cg_to_rear: float = 1.423  # m, l_r (bicycle)
    fallback_deceleration: float = 6.0  # m/s^2, braking plan when nothing else is left
    weights: MpcWeights = field(default_factory=MpcWeights)


def _interp_rows(rows: np.ndarray, shift: float) -> np.ndarray:
    """Rows (n, m) resampled at index + shift (linear, held at the last row)."""
    n = rows.shape[0]
    index = np.clip(np.arange(n) + shift, 0, n - 1)
    return np.array([np.interp(index, np.arange(n), rows[:, j]) for j in range(rows.shape[1])]).T.reshape(rows.shape)


class NlpPlanner:
    """The exact nonlinear MPC (paper section IV), or its kinematic-bicycle baseline (section V).

    ``model``: "double-integrator" or "kinematic-bicycle"; ``mode``: "realtime" (SQP with
    qrqp, capped iterations) or "converged" (IPOPT to tolerance). ``horizon`` must match the
    HorizonConfig that prepares the requests (steps, reference pieces and order).
    """

    def __init__(
        self,
        model: Model = "double-integrator",
        mode: Mode = "realtime",
        gamma: float = 0.155,
        horizon: HorizonConfig | None = None,
        settings: NlpSettings | None = None,
        name: str | None = None,
    ):
        if model not in REALTIME_ITERATIONS:
            raise ValueError(f"unknown model {model!r}: 'double-integrator' or 'kinematic-bicycle'")
        if mode not in ("realtime", "converged"):
            raise ValueError(f"unknown mode {mode!r}: 'realtime' or 'converged'")
        self.model: Model = model
        self.mode: Mode = mode
        self.horizon = horizon or HorizonConfig()
        self.settings = settings or NlpSettings()
        self.gamma = float(gamma)
        self.name = name or f"{'nlp' if model == 'double-integrator' else 'kinematic'}-{mode}"
        steps = round(self.horizon.horizon / self.horizon.step)
        pieces, order = (1, self.horizon.fit_order) if self.horizon.reference == "poly" else (self.horizon.spline_pieces, 3)
        nlp, self.layout, self._cost_terms = build_problem(
            model, steps, self.horizon.step, self.gamma, self.settings.weights, pieces, order, self.settings.obstacle_slots, self.settings.cg_to_front, self.settings.cg_to_rear
        )
        self._g = ca.Function("g", [nlp["x"], nlp["p"]], [nlp["g"]])
        self.iterations_cap = self.settings.max_iterations or REALTIME_ITERATIONS[model]
        if mode == "converged":
            options = {
                "print_time": False,
                "ipopt.print_level": 0,
                "ipopt.sb": "yes",
                "ipopt.tol": self.settings.ipopt_tolerance,
                "ipopt.max_iter": self.settings.ipopt_max_iterations,
            }
            self._solver = ca.nlpsol("mpc", "ipopt", nlp, options)
            # IPOPT's warm-start mode needs multipliers; a cold start uses its defaults.
            warm_options = {**options, "ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-4}
            self._warm_solver = ca.nlpsol("mpc_warm", "ipopt", nlp, warm_options)
        else:
            options = {
                "qpsol": "qrqp",
                "max_iter": self.iterations_cap,
                "print_header": False,
                "print_iteration": False,
                "print_status": False,
                "print_time": False,
                "error_on_fail": False,
                "convexify_strategy": "regularize",
                "qpsol_options": {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False},
            }
            self._solver = ca.nlpsol("mpc", "sqpmethod", nlp, options)
            self._warm_solver = self._solver
        self._lbg, self._ubg = self._constraint_bounds()
        self._previous: Plan | None = None
        self._warm: dict | None = None

    def _constraint_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        layout = self.layout
        lower, upper = [], []
        for name, rows in layout.g_blocks:
            count = rows * layout.steps
            if name == "dynamics":
                lower.append(np.zeros(count))
                upper.append(np.zeros(count))
            elif name == "envelope" and rows:
                lo = np.tile([-np.inf, -np.inf, -np.inf], layout.steps)
                hi = np.tile([1.0, 0.0, 0.0], layout.steps)
                lower.append(lo)
                upper.append(hi)
            elif name != "envelope":
                lower.append(np.zeros(count))
                upper.append(np.full(count, np.inf))
        return np.concatenate(lower), np.concatenate(upper)

    def _variable_bounds(self, request: PlanRequest, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        layout = self.layout
        sx_lo = np.full((layout.steps + 1, layout.nx), -np.inf)
        sx_hi = np.full((layout.steps + 1, layout.nx), np.inf)
        sx_lo[0] = sx_hi[0] = x0
        u_lo = np.full((layout.steps, layout.nu), -np.inf)
        u_hi = np.full((layout.steps, layout.nu), np.inf)
        a_min, a_max = request.a_min, request.a_max
        if self.model == "double-integrator":
            u_lo[:, DIU.UX], u_hi[:, DIU.UX] = a_min, a_max
        else:
            u_lo[:, KBU.A], u_hi[:, KBU.A] = a_min, a_max
            u_lo[:, KBU.DELTA], u_hi[:, KBU.DELTA] = -self.settings.max_steer, self.settings.max_steer
        sl_lo = np.full((layout.steps, len(SLACKS)), -np.inf)
        sl_lo[:, SLACKS.index("O_tol")] = 0.0
        sl_hi = np.full((layout.steps, len(SLACKS)), np.inf)
        return layout.join_w(sx_lo, u_lo, sl_lo), layout.join_w(sx_hi, u_hi, sl_hi)

    def reset(self) -> None:
        """Forget the previous plan and the warm start."""
        self._previous = None
        self._warm = None

    # ------------------------------------------------------------------ initial guesses
    def _rollout_guess(self, request: PlanRequest, x0: np.ndarray) -> np.ndarray:
        """A feasible first guess: the model coasting (zero controls) from x0, explicit Euler,
        with every slack set to the value its constraints require."""
        layout = self.layout
        states = np.zeros((layout.steps + 1, layout.nx))
        states[0] = x0
        controls = np.zeros((layout.steps, layout.nu))
        for k in range(layout.steps):
            if self.model == "double-integrator":
                f = double_integrator(states[k], controls[k], self.gamma)
            else:
                f = kinematic_bicycle(states[k], controls[k], self.settings.cg_to_front, self.settings.cg_to_rear)
            states[k + 1] = states[k] + request.step * f
        return layout.join_w(states, controls, self._slacks_for(request, states))

    def _slacks_for(self, request: PlanRequest, states: np.ndarray) -> np.ndarray:
        """The smallest slacks that satisfy eq. (14) for the states k = 1..K, (K, 4)."""
        if self.model == "double-integrator":
            x, y, sigma, v = states[1:, DI.X], states[1:, DI.Y], states[1:, DI.S], states[1:, DI.VX]
        else:
            x, y, sigma, v = states[1:, KB.X], states[1:, KB.Y], states[1:, KB.S], states[1:, KB.V]
        px, py = request.reference(sigma)
        obstacle = np.zeros_like(x)
        for parabola in request.obstacles[: self.settings.obstacle_slots]:
            obstacle = np.maximum(obstacle, parabola(x, y))
        return np.column_stack([np.abs(request.v_max - v), np.abs(x - px), np.abs(y - py), obstacle])

    def _shifted_guess(self, request: PlanRequest, x0: np.ndarray) -> dict | None:
        """The previous solution shifted to the new request's time and s0."""
        warm = self._warm
        if warm is None:
            return None
        shift = (request.time - warm["time"]) / request.step
        if not 0 <= shift < self.layout.steps / 2:
            return None
        states, controls, slacks = self.layout.split_w(warm["w"])
        states = _interp_rows(states, shift)
        s_index = DI.S if self.model == "double-integrator" else KB.S
        states[:, s_index] -= request.s0 - warm["s0"]
        states[0] = x0
        w = self.layout.join_w(states, _interp_rows(controls, shift), _interp_rows(slacks, shift))
        lam_x_states, lam_x_controls, lam_x_slacks = self.layout.split_w(warm["lam_x"])
        lam_x = self.layout.join_w(_interp_rows(lam_x_states, shift), _interp_rows(lam_x_controls, shift), _interp_rows(lam_x_slacks, shift))
        lam_g_blocks, offset = [], 0
        for _, rows in self.layout.g_blocks:
            block = warm["lam_g"][offset : offset + rows * self.layout.steps].reshape(self.layout.steps, rows) if rows else np.zeros((self.layout.steps, 0))
            lam_g_blocks.append(_interp_rows(block, shift).ravel() if rows else block.ravel())
            offset += rows * self.layout.steps
        return {"x0": w, "lam_x0": lam_x, "lam_g0": np.concatenate(lam_g_blocks)}

    # ------------------------------------------------------------------ solve
    def plan(self, request: PlanRequest) -> Plan:
        """Solve for ``request``; never raises on a solver failure (see module docstring)."""
        start = time.perf_counter()
        if request.steps != self.layout.steps or abs(request.step - self.horizon.step) > 1e-12:
            raise ValueError(f"plan request has {request.steps} steps of {request.step} s; {self.name} was built for {self.layout.steps} of {self.horizon.step} s")
        if not np.all(np.isfinite(request.state)):
            return self._fail(request, "invalid request", "state is not finite", start)
        params, dropped = pack_parameters(request, self.layout, self.model, self.settings.obstacle_slots)
        x0 = params[: self.layout.nx]
        lbx, ubx = self._variable_bounds(request, x0)
        guess = self._shifted_guess(request, x0)
        solver = self._warm_solver if guess else self._solver
        guess = guess or {"x0": self._rollout_guess(request, x0)}
        try:
            solution = solver(p=params, lbx=lbx, ubx=ubx, lbg=self._lbg, ubg=self._ubg, **guess)
        except RuntimeError as err:  # CasADi raises on evaluation errors (NaN in a function)
            return self._fail(request, "solver error", str(err).splitlines()[0], start)
        stats = solver.stats()
        w = np.asarray(solution["x"]).ravel()
        if not np.all(np.isfinite(w)):
            return self._fail(request, stats.get("return_status", "nan"), "solver returned non-finite values", start)
        violation = self._violation(w, params, lbx, ubx)
        status = str(stats.get("return_status", "unknown"))
        iterations = int(stats.get("iter_count", 0))
        solved = bool(stats.get("success", False))
        if self.mode == "realtime":
            solved = violation <= self.settings.accept_violation
        if not solved:
            return self._fail(request, status, f"solve not accepted: {status}, max violation {violation:.2e}", start, iterations)
        self._warm = {"w": w, "lam_x": np.asarray(solution["lam_x"]).ravel(), "lam_g": np.asarray(solution["lam_g"]).ravel(), "time": request.time, "s0": request.s0}
        terms = {n: float(v) for n, v in self._cost_terms(w=w, p=params).items()}
        solver_time = float(sum(v for k, v in stats.items() if k.startswith("t_wall_") and k != "t_wall_total" and isinstance(v, float)) or stats.get("t_wall_total", 0.0))
        message = f"{dropped} obstacles beyond the {self.settings.obstacle_slots} slots were ignored" if dropped else ""
        if dropped:
            logger.warning("%s: %s", self.name, message)
        plan = self._to_plan(request, w, status, iterations, float(solution["f"]), terms, violation, start, stats.get("t_wall_total", solver_time), message)
        self._previous = plan
        return plan

    def _violation(self, w: np.ndarray, params: np.ndarray, lbx: np.ndarray, ubx: np.ndarray) -> float:
        g = np.asarray(self._g(w, params)).ravel()
        over = np.concatenate([self._lbg - g, g - self._ubg, lbx - w, w - ubx])
        return float(np.max(over[np.isfinite(over)], initial=0.0))

    def _to_plan(self, request, w, status, iterations, cost, terms, violation, start, solver_time, message) -> Plan:
        states, controls, _ = self.layout.split_w(w)
        if self.model == "double-integrator":
            xy, heading, speed, accel, sigma = states[:, [DI.X, DI.Y]], states[:, DI.PSI], states[:, DI.VX], controls[:, DIU.UX], states[:, DI.S]
        else:
            xy, heading, speed, accel, sigma = states[:, [KB.X, KB.Y]], states[:, KB.PSI], states[:, KB.V], controls[:, KBU.A], states[:, KB.S]
        return Plan(
            t=request.time + request.step * np.arange(self.layout.steps + 1),
            xy=xy,
            heading=heading,
            speed=speed,
            accel=accel,
            sigma=sigma,
            states=states,
            controls=controls,
            model=self.model,
            success=True,
            status=status,
            cost=cost,
            cost_terms=terms,
            iterations=iterations,
            solve_time_s=time.perf_counter() - start,
            solver_time_s=float(solver_time),
            max_violation=violation,
            message=message,
            s0=request.s0,
        )

    def _fail(self, request: PlanRequest, status: str, message: str, start: float, iterations: int = 0) -> Plan:
        logger.info("%s at t = %.2f s: %s", self.name, request.time, message)
        self._warm = None
        previous = self._previous
        plan = shift_plan(previous, request, status, message) if previous is not None else None
        if plan is None:
            plan = braking_plan(request, self.settings.fallback_deceleration, self.model, status=status, message=message)
        self._previous = plan
        from dataclasses import replace

        return replace(plan, solve_time_s=time.perf_counter() - start, iterations=iterations)
