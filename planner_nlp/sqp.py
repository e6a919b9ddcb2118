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
microseconds instead of the ~50 us of a Python call with conversions (measured), and the QP
reads the Hessian and constraint Jacobian where ``qp_data`` wrote them.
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

from planner_nlp.stage import StageParameters


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level stdout: qpOASES prints its licence banner when created."""
    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "w") as devnull:
        os.dup2(devnull.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


_QP_INPUTS = ("lba", "uba", "lbx", "ubx", "lam_x0", "lam_a0")  # written by the SQP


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


class GaussNewtonSqp:
    """Built once from the per-stage functions ``rollout`` and ``qp_data``
    (:class:`planner_nlp.stage.StageFunctions`, compiled or not) and their constants c."""

    def __init__(
        self,
        functions: dict[str, ca.Function],
        constants: np.ndarray,
        qp_solvers: tuple[tuple[str, dict], ...] = (("qpoases", {}),),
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
        # The first solver is tried first; the next ones only when a QP fails (qpOASES stops on
        # degenerate QPs, e.g. "TQ factorisation", where DAQP still solves them).
        self._qp_solvers = qp_solvers
        self.forget_memory()

    def forget_memory(self) -> None:
        """New QP solvers, as built: the next solve starts without the active set the last
        one left (qpOASES hot-starts from it)."""
        data = self._qp_data.arrays
        shared = {"h": data["hessian"], "g": data["gradient"], "a": data["jacobian_g"]}
        self._qps = []
        with _quiet_stdout():
            for name, options in self._qp_solvers:
                conic = ca.conic(f"qp_{name}", name, self._pattern, options)
                self._qps.append(Buffered(conic, shared))
                # The next solvers read the same bounds and multipliers.
                shared = {**shared, **{k: self._qps[0].arrays[k] for k in _QP_INPUTS}}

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
        parameters; their reference pieces are chosen again at every iterate."""
        w, data = self._rollout.arrays["w"], self._qp_data.arrays
        self._rollout.arrays["x0"][:] = x0
        w[:] = w0
        qp = self._qps[0].arrays
        qp["lam_x0"][:] = 0.0
        qp["lam_a0"][:] = 0.0
        qp_time, step_norm, status = 0.0, np.inf, "max_iterations"
        iterations = 0
        lam_g, lam_x = np.zeros(self.n_g), np.zeros(self.n_w)
        for iterations in range(1, max_iterations + 1):  # noqa: B007 - the count is returned
            self._rollout()
            parameters.select(self._states)
            data["P"][:] = parameters.matrix.ravel()
            self._qp_data()
            qp["lbx"][:] = lbx - w
            qp["ubx"][:] = ubx - w
            qp["lba"][:] = lbg - data["g"]
            qp["uba"][:] = ubg - data["g"]
            start = time.perf_counter()
            for solver in self._qps:
                solver()
                solved = solver.succeeded()
                if solved:
                    break
            qp_time += time.perf_counter() - start
            if not solved:
                status = "qp_failed"
                break
            step = solver.arrays["x"]
            w += step
            lam_g, lam_x = solver.arrays["lam_a"].copy(), solver.arrays["lam_x"].copy()
            qp["lam_a0"][:] = lam_g
            qp["lam_x0"][:] = lam_x
            step_norm = float(np.max(np.abs(step)))
            if step_norm < tolerance:
                status = "converged"
                break
        return SqpResult(w.copy(), lam_g, lam_x, iterations, status, step_norm, qp_time)
