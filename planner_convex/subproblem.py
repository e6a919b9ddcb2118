"""The SCP's convex subproblem: one CVXPY model, compiled once, re-solved by one Clarabel solver.

The model (:class:`ConvexSubproblem`, CVXPY with Parameters, DPP) is the paper's MPC
linearized about a trajectory (x_bar, u_bar), the rollout of u_bar: the Euler dynamics as
x_{k+1} = A_k x_k + B_k u_k + c_k, entry by entry where A_k - I and B_k can be nonzero
(the planning model's :class:`planner_convex.linearize.ConvexModel`: eq. (7) or the point
mass, which also keeps v >= 0), the friction ellipse (a
second-order cone per stage), the polygon, a_min <= u_x <= a_max, the obstacle parabolas'
tangent planes (slack o per stage, per slot), the road corridor (slack r per stage), and the
cost of eq. (13) with the reference linearized per stage, p(sigma) ~ a + b sigma, plus the
proximal term rho (|x - x_bar|^2 + |u - u_bar|^2). That term and the speed term are written
expanded, e.g. rho |x|^2 - 2 rho x_bar . x (+ a constant the argmin ignores), so that CVXPY
puts the quadratic form on the variables themselves instead of on auxiliary copies of them
(:meth:`ConvexSubproblem._model`); the objective's quadratic part then holds no parameter,
and the matrix P is built once.

Compiled once: ``problem.get_problem_data(cp.CLARABEL)`` gives the parameter program (the
ParamConeProg of CVXPY's chain), whose A, b, q are affine in the parameter vector. Every
solve applies the parameter values to it (``apply_parameters``: one sparse product, no
reduction re-run), writes the result into one persistent ``clarabel.DefaultSolver`` with
``update`` (the sparsity pattern is the parameter program's, fixed whatever the values, zeros
kept), solves, and reads the controls back through the program's variable columns
(``split_solution``). Presolve is off (Clarabel allows no data update after it).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from cvxpy.cvxcore.python import canonInterface
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones

from nearlimit.cost import MpcWeights
from nearlimit.envelope import POLYGON_ROWS
from planner_convex.linearize import DOUBLE_INTEGRATOR, ConvexModel

logger = logging.getLogger(__name__)

SOLVED = "Solved"  # Clarabel's status of a solve to its full tolerances


@dataclass(frozen=True)
class ClarabelSettings:
    """Clarabel's settings for the SCP subproblems, chosen by measurement (README
    "planner_convex"): on the subproblems of 240 recorded requests, iterative refinement
    took a third of each solve and changed no solution beyond the tolerances, equilibration
    kept the p95 iterations lower (17 against 21); on the 720 requests of ``nearlimit bench``,
    tolerance 1e-7 planned within 4e-4 of the cost 1e-8 plans (median 5e-10) at 0.3 ms less
    per plan, 1e-6 within 1.2 %."""

    tolerance: float = 1e-7  # Clarabel's tol_gap_abs, tol_gap_rel and tol_feas
    iterative_refinement: bool = False  # refine each KKT solve
    equilibrate: bool = True  # Ruiz scaling, computed when the solver is built
    max_iterations: int = 50  # interior-point iterations
    direct_solve_method: str = "qdldl"  # Clarabel's sparse LDL^T
    refine_on_failure: bool = True  # a solve short of the tolerances is repeated with refinement

    def to_clarabel(self, refine: bool = False) -> clarabel.DefaultSettings:
        """Clarabel's settings; ``refine`` turns iterative refinement on."""
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.presolve_enable = False  # Clarabel allows no data update after presolve
        settings.input_sparse_dropzeros = False  # the pattern must stay the program's
        settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = self.tolerance
        settings.iterative_refinement_enable = self.iterative_refinement or refine
        settings.equilibrate_enable = self.equilibrate
        settings.max_iter = self.max_iterations
        settings.direct_solve_method = self.direct_solve_method
        return settings


@dataclass(frozen=True)
class SubproblemSolution:
    """One subproblem solve. ``controls`` (K, 2) m/s^2 is None unless ``solved``."""

    solved: bool  # Clarabel reached its full tolerances and the controls are finite
    status: str  # Clarabel's status, or why there was no solve
    controls: np.ndarray | None
    iterations: int  # interior-point iterations, both solves' when it was refined
    solve_time_s: float  # wall time of Clarabel's update and solves (its own solve_time
    # adds the setup of the solver's construction, about 0.3 ms here, to every solve)
    refined: bool = False  # solved again with iterative refinement after falling short


def parameter_shapes(
    steps: int, obstacle_slots: int, model: ConvexModel = DOUBLE_INTEGRATOR
) -> dict[str, tuple[int, ...]]:
    """Name -> shape of every parameter of the subproblem with K = ``steps`` stages, for a
    model of n = ``model.nx`` states.

    first (n,): A_0 x_0 + c_0, the part of x_1 the controls do not move; jacobian
    (K - 1, len(model.state_entries)): A_k's entries there, k = 1..K-1; control_gain
    (K, len(model.control_entries)): B_k's, k = 0..K-1; offset (K - 1, n): c_k, k = 1..K-1;
    ax, bx, ay, by (K,): the reference lines; v_max (K,) m/s; inv_axes (K, 2): 1 / (alpha,
    beta); poly_a (POLYGON_ROWS, 2), poly_b (POLYGON_ROWS,): the polygon, padded
    (:meth:`nearlimit.envelope.AccelerationEnvelope.padded_polygon`); a_min, a_max (): m/s^2; g0, gx, gy
    (K, slots): the parabolas' tangent planes; x_bar (K, n) (states 1..K), u_bar (K, 2): the
    linearization point; road_nx, road_ny, road_lo, road_hi (K,): the corridor
    (:func:`nearlimit.corridor.road_corridor`). Per-stage rows are stages 1..K for states
    and 0..K-1 for controls.
    """
    K, slots, n = steps, obstacle_slots, model.nx
    return {
        "first": (n,),
        "jacobian": (K - 1, len(model.state_entries)),
        "control_gain": (K, len(model.control_entries)),
        "offset": (K - 1, n),
        "ax": (K,), "bx": (K,), "ay": (K,), "by": (K,),
        "v_max": (K,),
        "inv_axes": (K, 2),
        "poly_a": (POLYGON_ROWS, 2), "poly_b": (POLYGON_ROWS,),
        "a_min": (), "a_max": (),
        "g0": (K, slots), "gx": (K, slots), "gy": (K, slots),
        "x_bar": (K, n), "u_bar": (K, 2),
        "road_nx": (K,), "road_ny": (K,), "road_lo": (K,), "road_hi": (K,),
    }  # fmt: skip


class ConvexSubproblem:
    """The linearized MPC (module docstring) for ``steps`` stages of ``model``; :meth:`solve`
    it with a full set of parameter values (:func:`parameter_shapes`)."""

    def __init__(
        self,
        steps: int,
        weights: MpcWeights,
        trust_weight: float,
        obstacle_slots: int,
        solver_settings: ClarabelSettings,
        model: ConvexModel = DOUBLE_INTEGRATOR,
    ):
        self.steps = steps
        self.model = model
        self.solver_settings = solver_settings
        self.parameters = {
            name: cp.Parameter(shape, name=name)
            for name, shape in parameter_shapes(steps, obstacle_slots, model).items()
        }
        self.problem, self._u = self._model(weights, trust_weight, obstacle_slots)
        if not self.problem.is_dpp():
            raise RuntimeError(
                "the SCP subproblem is not DPP: it would be recompiled at every solve"
            )
        self._compile()
        self._solver: clarabel.DefaultSolver | None = None
        self.solver_builds = 0  # Clarabel solvers built so far (one, then updated in place)

    def _model(self, weights: MpcWeights, rho: float, slots: int):
        """The CVXPY problem and its control variable. The states are variables for stages
        1..K only (x_0 is data), one variable per state component, so that every squared
        state term but the tracking one is a multiple of a whole variable's sum of squares,
        which CVXPY keeps as a quadratic form on the variable itself (a term on a slice or on
        an affine expression gets an auxiliary copy: K more variables and equality rows).
        The slacks carry no o >= 0, r >= 0 rows: a negative slack would only tighten its
        constraints and raise its cost, so the optimum never takes one."""
        K, p, model = self.steps, self.parameters, self.model
        rows = tuple(model.states)
        x = {row: cp.Variable(K, name=f"x_{row.name}") for row in rows}
        u = cp.Variable((K, 2), name="u")
        o = cp.Variable(K, name="o_tol")  # obstacle slack
        r = cp.Variable(K, name="r_tol")  # road-corridor slack (nearlimit.corridor)
        step = {row: x[row][:-1] + p["offset"][:, row] for row in rows}  # x_{k+1}, k = 1..K-1
        for e, (row, col) in enumerate(model.state_entries):
            step[row] = step[row] + cp.multiply(p["jacobian"][:, e], x[rows[col]][:-1])
        first = {row: p["first"][row] for row in rows}  # x_1
        for e, (row, col) in enumerate(model.control_entries):
            gain = p["control_gain"][:, e]
            first[rows[row]] = first[rows[row]] + gain[0] * u[0, col]
            step[rows[row]] = step[rows[row]] + cp.multiply(gain[1:], u[1:, col])
        constraints = [x[row][0] == first[row] for row in rows]
        constraints += [x[row][1:] == step[row] for row in rows]
        speed = x[rows[model.indices.speed]]
        if model.standstill:
            constraints.append(speed >= 0)
        # the friction ellipse |(u_x / alpha, u_y / beta)| <= 1 as a cone with a constant bound
        constraints += [cp.SOC(np.ones(K), cp.multiply(p["inv_axes"], u), axis=1)]
        constraints += [
            u @ p["poly_a"].T
            <= np.ones((K, 1)) @ cp.reshape(p["poly_b"], (1, POLYGON_ROWS), order="C"),
            u[:, 0] >= p["a_min"],
            u[:, 0] <= p["a_max"],
        ]
        index = model.indices
        X, Y, sigma = x[rows[index.x]], x[rows[index.y]], x[rows[index.s]]
        for j in range(slots):
            plane = p["g0"][:, j] + cp.multiply(p["gx"][:, j], X) + cp.multiply(p["gy"][:, j], Y)
            constraints.append(o >= plane)
        across = cp.multiply(p["road_nx"], X) + cp.multiply(p["road_ny"], Y)
        constraints += [across <= p["road_hi"] + r, across >= p["road_lo"] - r]
        w = weights
        proximal = sum(
            rho * cp.sum_squares(x[row]) - 2 * rho * (p["x_bar"][:, row] @ x[row]) for row in rows
        )
        cost = (
            w.speed * (cp.sum_squares(speed) - 2 * (p["v_max"] @ speed))  # |v_max - v|^2
            + w.overspeed * cp.sum_squares(cp.pos(speed - p["v_max"]))
            + w.x * cp.sum_squares(X - p["ax"] - cp.multiply(p["bx"], sigma))
            + w.y * cp.sum_squares(Y - p["ay"] - cp.multiply(p["by"], sigma))
            + w.obstacle * cp.sum_squares(o)
            + w.road * cp.sum_squares(r)
            + (w.control + rho) * cp.sum_squares(u)
            - 2 * rho * cp.sum(cp.multiply(p["u_bar"], u))
            + proximal
        )
        return cp.Problem(cp.Minimize(cost), constraints), u

    def _compile(self) -> None:
        """CVXPY's reductions, run once (with placeholder values: the program is affine in
        the parameters, its pattern independent of their values)."""
        for parameter in self.parameters.values():
            parameter.value = np.ones(parameter.shape)
        data, _, _ = self.problem.get_problem_data(cp.CLARABEL)
        program = data[cp.settings.PARAM_PROB]
        if program.P is None or program.P[:, :-1].nnz:
            raise RuntimeError("the SCP subproblem's quadratic cost must not depend on parameters")
        self._program = program
        self._P = sp.triu(data[cp.settings.P]).tocsc()
        self._cones = dims_to_solver_cones(data["dims"])
        self._data_map = ProgramData(program)

    def forget_solver(self) -> None:
        """The next :meth:`solve` builds a new Clarabel solver (and its equilibration) from its
        own data, as a subproblem just built would."""
        self._solver = None

    def solve(self, values: Mapping[str, np.ndarray]) -> SubproblemSolution:
        """Solve with ``values`` (name -> array of :func:`parameter_shapes`); never raises on a
        solver failure (the solution is then not ``solved``, with the reason as status)."""
        if values.keys() != self.parameters.keys():
            missing = sorted(self.parameters.keys() - values.keys())
            unknown = sorted(values.keys() - self.parameters.keys())
            raise ValueError(f"subproblem parameters: missing {missing}, unknown {unknown}")
        by_id = {}
        for name, parameter in self.parameters.items():
            value = np.asarray(values[name], dtype=float)
            if value.shape != parameter.shape:
                raise ValueError(
                    f"subproblem parameter {name}: shape {value.shape}, expected {parameter.shape}"
                )
            by_id[parameter.id] = value
        vector = self._data_map.parameter_vector(by_id)
        if not np.all(np.isfinite(vector)):
            bad = [name for name in self.parameters if not np.all(np.isfinite(values[name]))]
            return SubproblemSolution(False, f"parameters {bad} are not finite", None, 0, 0.0)
        q, A, b = self._data_map.apply(vector)
        try:
            start = time.perf_counter()
            solver = self._updated_solver(q, A, b)
            attempts = [solver.solve()]
            if str(attempts[0].status) != SOLVED and self.solver_settings.refine_on_failure:
                attempts.append(self._refined_solve(solver))
            solver_time = time.perf_counter() - start
        except Exception as err:  # Clarabel raises a bare Exception on data it cannot take
            self._solver = None
            return SubproblemSolution(False, f"Clarabel error: {err}", None, 0, 0.0)
        solution = attempts[-1]
        status = str(solution.status)
        controls = self._program.split_solution(np.array(solution.x), [self._u.id])[self._u.id]
        solved = status == SOLVED and bool(np.all(np.isfinite(controls)))
        return SubproblemSolution(
            solved,
            status,
            np.array(controls) if solved else None,
            sum(int(a.iterations) for a in attempts),
            solver_time,
            refined=len(attempts) > 1,
        )

    def _refined_solve(self, solver: clarabel.DefaultSolver):
        """The same data solved again with iterative refinement on each KKT solve (measured:
        without it 1 of 1440 subproblems of the benchmark's requests ended AlmostSolved, and
        with it always, each solve took 1.5x as long); the solver's settings are put back."""
        solver.update(settings=self.solver_settings.to_clarabel(refine=True))
        try:
            return solver.solve()
        finally:
            solver.update(settings=self.solver_settings.to_clarabel())

    def _updated_solver(self, q: np.ndarray, A: sp.csc_array, b: np.ndarray):
        """The persistent solver holding this data: updated in place (A's pattern is the
        program's, :class:`ProgramData`), or built at the first solve and after
        :meth:`forget_solver`."""
        if self._solver is None:
            self._solver = clarabel.DefaultSolver(
                self._P, q, A, b, self._cones, self.solver_settings.to_clarabel()
            )
            self.solver_builds += 1
        else:
            self._solver.update(q=q, A=A.data, b=b)
        return self._solver


class ProgramData:
    """Clarabel's data (q, A, b) of a compiled CVXPY parameter program, for parameter values.

    What ``ParamConeProg.apply_parameters`` computes (tests/test_planner_convex.py checks the
    two agree), without its per-call sparse-matrix assembly (0.56 ms a call measured here,
    against 0.03 ms): the program's reduced tensor maps the parameter vector to the values
    of A and b at a pattern fixed when it was compiled, explicit zeros included, so A is the
    same pattern for every parameter value and Clarabel's solver can be updated in place.
    """

    def __init__(self, program):
        program.reduced_A.cache()
        indices, indptr, (rows, columns) = program.reduced_A.problem_data_index
        variables = program.x.size
        if columns != variables + 1:
            raise RuntimeError("the parameter program's tensor has an unexpected layout")
        self._program = program
        self._A_map = program.reduced_A.reduced_mat.tocsr()
        # rows: q, then the objective's constant (CVXPY before 1.7.3 called it c)
        self._q_map = (program.q if hasattr(program, "q") else program.c).tocsr()
        self._split = int(indptr[variables])  # values of A, then of b's nonzero rows
        self._A_pattern = (indices[: self._split], indptr[: variables + 1], (rows, variables))
        self._b_rows = indices[self._split :]
        self._variables = variables

    def parameter_vector(self, by_id: Mapping[int, np.ndarray]) -> np.ndarray:
        """CVXPY's parameter vector (the values flattened column-major, then a 1) from
        parameter values by parameter id."""
        program = self._program
        return canonInterface.get_parameter_vector(
            program.total_param_size,
            program.param_id_to_col,
            program.param_id_to_size,
            by_id.__getitem__,
        )

    def apply(self, vector: np.ndarray) -> tuple[np.ndarray, sp.csc_array, np.ndarray]:
        """(q (n,), A (m, n), b (m,)) for Clarabel's min x'Px/2 + q'x, A x + s = b, s in the
        cones, from a :meth:`parameter_vector`."""
        values = self._A_map @ vector
        indices, indptr, shape = self._A_pattern
        # the program holds A x + b in the cones; Clarabel wants A x + s = b: A is negated
        A = sp.csc_array((-values[: self._split], indices, indptr), shape=shape)
        b = np.zeros(shape[0])
        b[self._b_rows] = values[self._split :]
        q = (self._q_map @ vector)[: self._variables]
        return q, A, b
