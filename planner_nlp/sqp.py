"""A Gauss-Newton SQP with full steps: the real-time iteration scheme of ACADO.

The MPC cost is a sum of squares |r(w)|^2 (:func:`planner_nlp.problem.build_problem`), so
its Gauss-Newton Hessian 2 J_r^T J_r is positive semidefinite and needs no constraint
curvature: every QP is convex, whatever the iterate. Each iteration linearizes the
constraints, solves the QP with a CasADi conic solver (the planner's default is qpOASES,
warm-started with the previous active set) and takes the full step, as ACADO's real-time iterations do; a
small diagonal term (``regularization``) keeps the QP strictly convex in the directions the
cost does not see. CasADi's own ``sqpmethod`` uses the exact Hessian with a line search:
measured on the paper's path it needed 20 iterations where this needs 5 (README
"planner_nlp").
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


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level stdout: qpOASES prints its licence banner when created and an error
    cascade on a failed QP, whatever its printLevel. A failed QP is reported in the result."""
    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "w") as devnull:
        os.dup2(devnull.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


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
    """Built once from symbols w, p, residual r(w, p) and constraints g(w, p)."""

    def __init__(
        self,
        w: ca.SX,
        p: ca.SX,
        residual: ca.SX,
        g: ca.SX,
        qp_solvers: tuple[tuple[str, dict], ...] = (("qpoases", {}),),
        regularization: float = 1e-6,
    ):
        jac_r = ca.jacobian(residual, w)
        hessian = 2 * ca.mtimes(jac_r.T, jac_r) + regularization * ca.SX.eye(w.numel())
        gradient = 2 * ca.mtimes(jac_r.T, residual)
        jac_g = ca.jacobian(g, w)
        self._qp_data = ca.Function("qp_data", [w, p], [hessian, gradient, jac_g, g])
        # The first solver is tried first; the next ones only when a QP fails (qpOASES stops on
        # degenerate QPs, e.g. "TQ factorisation", where DAQP still solves them).
        self._pattern = {"h": hessian.sparsity(), "a": jac_g.sparsity()}
        self._qp_solvers = qp_solvers
        self.forget_memory()
        self.n_w, self.n_g = w.numel(), g.numel()

    def forget_memory(self) -> None:
        """New QP solvers, as built: the next solve starts without the active set the last
        one left (qpOASES hot-starts from it)."""
        with _quiet_stdout():
            self._qps = [
                ca.conic(f"qp_{name}", name, self._pattern, options)
                for name, options in self._qp_solvers
            ]

    def solve(
        self,
        w0,
        p,
        lbx,
        ubx,
        lbg,
        ubg,
        lam_g0=None,
        lam_x0=None,
        max_iterations: int = 5,
        tolerance: float = 1e-8,
    ) -> SqpResult:
        """Up to ``max_iterations`` full Gauss-Newton steps from w0; stops early when the step
        is below ``tolerance`` (infinity norm)."""
        w = np.array(w0, dtype=float)
        lam_g = np.zeros(self.n_g) if lam_g0 is None else np.array(lam_g0, dtype=float)
        lam_x = np.zeros(self.n_w) if lam_x0 is None else np.array(lam_x0, dtype=float)
        qp_time, step_norm, status = 0.0, np.inf, "max_iterations"
        iterations = 0
        for iterations in range(1, max_iterations + 1):  # noqa: B007 - the count is returned
            h, grad, a, g = self._qp_data(w, p)
            g = np.asarray(g).ravel()
            start = time.perf_counter()
            for qp in self._qps:
                with _quiet_stdout():
                    sol = qp(
                        h=h,
                        g=grad,
                        a=a,
                        lbx=lbx - w,
                        ubx=ubx - w,
                        lba=lbg - g,
                        uba=ubg - g,
                        x0=np.zeros(self.n_w),
                        lam_x0=lam_x,
                        lam_a0=lam_g,
                    )
                solved = bool(qp.stats().get("success", False))
                if solved:
                    break
            qp_time += time.perf_counter() - start
            if not solved:
                status = "qp_failed"
                break
            step = np.asarray(sol["x"]).ravel()
            w = w + step
            lam_g = np.asarray(sol["lam_a"]).ravel()
            lam_x = np.asarray(sol["lam_x"]).ravel()
            step_norm = float(np.max(np.abs(step)))
            if step_norm < tolerance:
                status = "converged"
                break
        return SqpResult(w, lam_g, lam_x, iterations, status, step_norm, qp_time)
