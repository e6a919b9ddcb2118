"""A Gauss-Newton SQP with full steps: the real-time iteration scheme of ACADO.

The MPC cost is a sum of squares |r(w)|^2 (:func:`planner_nlp.problem.stage_terms`), so
its Gauss-Newton Hessian 2 J_r^T J_r is positive semidefinite and needs no constraint
curvature: every QP is convex, whatever the iterate. Each iteration linearizes the
constraints, solves the QP with a CasADi conic solver and takes the full step, as ACADO's
real-time iterations do; a small diagonal term (the stage functions' regularization) keeps
the QP strictly convex in the directions the cost does not see. CasADi's own ``sqpmethod``
uses the exact Hessian with a line search: measured on the paper's path it needed 20
iterations where this needs 5 (README "planner_nlp").

The QP data come from the per-stage functions (:mod:`planner_nlp.stage`), with each stage's
reference piece chosen again at every iterate (:class:`planner_nlp.stage.StageParameters`),
so every QP is the whole-reference NLP's. All functions are evaluated through CasADi's
buffer interface on numpy arrays bound once (:class:`Buffered`): a call costs a few
microseconds instead of the ~50 us of a Python call with conversions (measured); the QP's
data are picked out of ``qp_data``'s outputs by index arrays made once per :class:`QpPattern`.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass

import casadi as ca
import numpy as np

from nearlimit.envelope import POLYGON_ROWS
from planner_nlp.problem import ROAD_ROWS, SLACKS, Layout
from planner_nlp.stage import StageParameters


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level stdout: qpOASES prints its licence banner when created, and an error
    cascade on a failed QP."""
    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "w") as devnull:
        os.dup2(devnull.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


_QP_INPUTS = ("h", "g", "a", "lba", "uba", "lbx", "ubx", "lam_x0", "lam_a0")  # the SQP writes


class Buffered:
    """A CasADi function evaluated in place: each input and output is a numpy array (its
    nonzeros, column-major) bound to the function once. Write the inputs in place
    (``array[...] = ...``), call, read the outputs. ``shared`` gives arrays to bind instead of
    new ones, by input or output name (one function's output as another's input)."""

    def __init__(self, function: ca.Function, shared: dict[str, np.ndarray] | None = None):
        shared = shared or {}
        self.function = function
        self._buffer, self._evaluate = function.buffer()
        self.arrays: dict[str, np.ndarray] = {}
        for i, name in enumerate(function.name_in()):
            self.arrays[name] = shared.get(name, np.zeros(function.nnz_in(i)))
            self._buffer.set_arg(i, memoryview(self.arrays[name]))
        for i, name in enumerate(function.name_out()):
            self.arrays[name] = shared.get(name, np.zeros(function.nnz_out(i)))
            self._buffer.set_res(i, memoryview(self.arrays[name]))

    def __call__(self) -> None:
        self._evaluate()

    def succeeded(self) -> bool:
        """The last call's ``success`` statistic (conic solvers)."""
        return bool(self._buffer.stats().get("success", False))


@dataclass(frozen=True)
class SqpResult:
    """Outcome of one SQP solve."""

    w: np.ndarray  # primal solution
    lam_g: np.ndarray  # constraint multipliers
    lam_x: np.ndarray  # bound multipliers
    iterations: int
    status: str  # "converged", "max_iterations" or "qp_failed"
    step_norm: float  # infinity norm of the last step
    qp_time_s: float  # time inside the QP solver, s


@dataclass(frozen=True)
class QpPattern:
    """Which of the QP's variables and rows a solve can use: the obstacle slots some stage
    sees, whether the road has edges, and the envelope's own polygon rows (the padding rows
    0 u <= 1 never bind). The others are exact duplicates (an unseen slot's
    row O_tol - 0 p >= 0 is the bound O_tol >= 0; with no slot seen O_tol = 0 at the optimum;
    on a road without edges the corridor's rows, 1e4 m away, never bind and R_tol = 0), so
    leaving them out changes no step: measured on the bench's QPs, DAQP then took 76 us
    instead of 191 (median) and qpOASES 98 instead of 178, the same steps."""

    seen_slots: tuple[bool, ...]
    road: bool
    polygon_rows: int

    def indices(self, layout: Layout) -> tuple[np.ndarray, np.ndarray]:
        """(variables, rows) kept, indices into w and g (:class:`planner_nlp.problem.Layout`)."""
        steps, nu = layout.steps, layout.nu
        slack = steps * nu + len(SLACKS) * np.arange(steps)
        variables = [np.arange(steps * nu)]
        if any(self.seen_slots):
            variables.append(slack)
        if self.road:
            variables.append(slack + 1)
        env_rows = steps * layout.n_env
        obstacle_rows = env_rows + layout.slots * np.arange(steps)
        # the ellipse and the polygon's own rows, then the rows after the padded polygon
        own_rows = np.arange(1 + self.polygon_rows)
        own_rows = np.concatenate([own_rows, np.arange(1 + POLYGON_ROWS, layout.n_env)])
        rows = [(layout.n_env * np.arange(steps)[:, None] + own_rows).ravel()]
        rows += [obstacle_rows + j for j, seen in enumerate(self.seen_slots) if seen]
        if self.road:
            start = env_rows + steps * layout.slots
            rows.append(np.arange(start, start + steps * ROAD_ROWS))
        return np.sort(np.concatenate(variables)), np.sort(np.concatenate(rows))


class _ReducedQp:
    """The QP of one :class:`QpPattern`: its solvers (the first tried first, the next ones
    only when it fails), their data arrays, and where those come from in the full QP's."""

    def __init__(
        self,
        pattern: dict[str, ca.Sparsity],
        variables: np.ndarray,
        rows: np.ndarray,
        solvers: tuple[tuple[str, dict], ...],
    ):
        self.variables, self.rows = variables, rows
        sparsity = {}
        self.maps = {}
        for name, keep_rows in (("h", variables), ("a", rows)):
            numbered = ca.DM(pattern[name], np.arange(1.0, pattern[name].nnz() + 1.0))
            sub = numbered[keep_rows.tolist(), variables.tolist()]
            sparsity[name] = sub.sparsity()
            self.maps[name] = np.asarray(sub.nonzeros(), dtype=int) - 1
        self.solvers: list[Buffered] = []
        shared: dict[str, np.ndarray] = {}
        with _quiet_stdout():
            for name, options in solvers:
                self.solvers.append(
                    Buffered(ca.conic(f"qp_{name}", name, sparsity, options), shared)
                )
                # The next solvers read the same data.
                shared = {k: self.solvers[0].arrays[k] for k in _QP_INPUTS}
        self.arrays = self.solvers[0].arrays


class GaussNewtonSqp:
    """Built once from the per-stage functions ``rollout`` and ``qp_data``
    (:class:`planner_nlp.stage.StageFunctions`, compiled or not) and their constants c."""

    def __init__(
        self,
        functions: dict[str, ca.Function],
        constants: np.ndarray,
        layout: Layout,
        qp_solvers: tuple[tuple[str, dict], ...] = (("daqp", {}),),
    ):
        qp_data = functions["qp_data"]
        self.n_w, self.n_g = qp_data.nnz_in(1), qp_data.nnz_out(3)
        self._rollout = Buffered(functions["rollout"])
        self._qp_data = Buffered(
            qp_data, {"x0": self._rollout.arrays["x0"], "w": self._rollout.arrays["w"]}
        )
        self._rollout.arrays["c"][:] = constants
        self._qp_data.arrays["c"][:] = constants
        nx = functions["rollout"].size1_out(0)
        self._states = self._rollout.arrays["states"].reshape(-1, nx)  # (K+1, nx), a view
        self._pattern = {"h": qp_data.sparsity_out(0), "a": qp_data.sparsity_out(2)}
        self._layout = layout
        self._qp_solvers = qp_solvers
        self.forget_memory()

    def forget_memory(self) -> None:
        """New QP solvers, as built: the next solve starts without the active set the last
        one left (qpOASES hot-starts from it). One set per :class:`QpPattern`, made when a
        solve first needs it."""
        self._qps: dict[QpPattern, _ReducedQp] = {}

    def _reduced(self, pattern: QpPattern) -> _ReducedQp:
        if pattern not in self._qps:
            variables, rows = pattern.indices(self._layout)
            self._qps[pattern] = _ReducedQp(self._pattern, variables, rows, self._qp_solvers)
        return self._qps[pattern]

    def states(self, x0: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The states (K+1, nx) that x0 (nx,) and w give (eq. 11b)."""
        self._rollout.arrays["x0"][:] = x0
        self._rollout.arrays["w"][:] = w
        self._rollout()
        return self._states.copy()

    def solve(
        self,
        w0: np.ndarray,
        x0: np.ndarray,
        parameters: StageParameters,
        lbx: np.ndarray,
        ubx: np.ndarray,
        lbg: np.ndarray,
        ubg: np.ndarray,
        max_iterations: int = 5,
        tolerance: float = 1e-8,
    ) -> SqpResult:
        """Up to ``max_iterations`` full Gauss-Newton steps from w0; stops early when the step
        is below ``tolerance`` (infinity norm). ``parameters`` are the solve's per-stage
        parameters; their reference pieces are chosen again at every iterate. The slacks the
        solve's :class:`QpPattern` leaves out start, and stay, at their optimum 0."""
        reduced = self._reduced(
            QpPattern(parameters.seen_slots, parameters.road_bounded, parameters.polygon_rows)
        )
        keep, rows = reduced.variables, reduced.rows
        w, data = self._rollout.arrays["w"], self._qp_data.arrays
        self._rollout.arrays["x0"][:] = x0
        w[:] = 0.0
        w[keep] = w0[keep]
        qp = reduced.arrays
        qp["lam_x0"][:] = 0.0
        qp["lam_a0"][:] = 0.0
        lbx, ubx, lbg, ubg = lbx[keep], ubx[keep], lbg[rows], ubg[rows]
        qp_time, step_norm, status = 0.0, np.inf, "max_iterations"
        iterations = 0
        for iterations in range(1, max_iterations + 1):  # noqa: B007 - the count is returned
            self._rollout()
            parameters.select(self._states)
            data["P"][:] = parameters.matrix.ravel()
            self._qp_data()
            g = data["g"][rows]
            qp["h"][:] = data["hessian"][reduced.maps["h"]]
            qp["a"][:] = data["jacobian_g"][reduced.maps["a"]]
            qp["g"][:] = data["gradient"][keep]
            qp["lbx"][:] = lbx - w[keep]
            qp["ubx"][:] = ubx - w[keep]
            qp["lba"][:] = lbg - g
            qp["uba"][:] = ubg - g
            start = time.perf_counter()
            for attempt, solver in enumerate(reduced.solvers):
                # A backup (qpOASES) prints an error cascade on a failed QP, whatever its
                # printLevel; a failed QP is reported in the result.
                with _quiet_stdout() if attempt else contextlib.nullcontext():
                    solver()
                solved = solver.succeeded()
                if solved:
                    break
            qp_time += time.perf_counter() - start
            if not solved:
                status = "qp_failed"
                break
            step = solver.arrays["x"]
            w[keep] += step
            qp["lam_a0"][:] = solver.arrays["lam_a"]
            qp["lam_x0"][:] = solver.arrays["lam_x"]
            step_norm = float(np.max(np.abs(step)))
            if step_norm < tolerance:
                status = "converged"
                break
        lam_g, lam_x = np.zeros(self.n_g), np.zeros(self.n_w)
        lam_g[rows], lam_x[keep] = qp["lam_a0"], qp["lam_x0"]
        return SqpResult(w.copy(), lam_g, lam_x, iterations, status, step_norm, qp_time)
