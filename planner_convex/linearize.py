"""Linearizations the SCP needs, as plain numpy (the model itself is nearlimit.models).

- :func:`euler_jacobians`: the explicit-Euler step of the double integrator, eq. (11b),
  x+ = x + h f_2di(x, u), as x+ ~ A x + B u + c around (x_bar, u_bar).
- :func:`reference_lines`: p(s) ~ a + b s around s_bar, for p_X and p_Y.
- :func:`parabola_planes`: p_o(X, Y) ~ g0 + gx X + gy Y around (X_bar, Y_bar). The parabola is
  a concave function of position (p_o = eta_v - side eta - a xi^2 with a > 0), so its tangent
  plane lies above it everywhere: O_tol >= plane implies O_tol >= p_o. The linearized
  constraint is conservative (tests/test_planner_convex.py checks it).
"""

from __future__ import annotations

import numpy as np

from nearlimit.models import DIU, double_integrator
from nearlimit.planning import DI, PlanRequest

# Where the Euler step's Jacobians can be nonzero: A = I + h df/dx has these off-identity
# entries (row, column), B = h df/du these; every other entry of A - I and of B is exactly 0.
STATE_JACOBIAN_ENTRIES = (
    (DI.X, DI.PSI), (DI.X, DI.VX), (DI.X, DI.VY),
    (DI.Y, DI.PSI), (DI.Y, DI.VX), (DI.Y, DI.VY),
    (DI.PSI, DI.VPSI),
    (DI.S, DI.VX), (DI.S, DI.VY),
)  # fmt: skip
CONTROL_JACOBIAN_ENTRIES = ((DI.VX, DIU.UX), (DI.VY, DIU.UY), (DI.VPSI, DIU.UY))


def euler_jacobians(states: np.ndarray, controls: np.ndarray, step: float, gamma: float):
    """(A (K, 7, 7), B (K, 7, 2), c (K, 7)) of the Euler step around states (K+1, 7) (the
    last one unused), controls (K, 2): x+ ~ A_k x + B_k u + c_k, exact at (x_k, u_k).
    Nonzero only at the identity, :data:`STATE_JACOBIAN_ENTRIES` and
    :data:`CONTROL_JACOBIAN_ENTRIES`."""
    steps = controls.shape[0]
    x = states[:steps]
    psi, vx, vy = x[:, DI.PSI], x[:, DI.VX], x[:, DI.VY]
    cs, sn = np.cos(psi), np.sin(psi)
    speed = np.maximum(np.hypot(vx, vy), 1e-6)
    A = np.tile(np.eye(7), (steps, 1, 1))
    A[:, DI.X, DI.PSI] = step * (-vx * sn - vy * cs)
    A[:, DI.X, DI.VX] = step * cs
    A[:, DI.X, DI.VY] = -step * sn
    A[:, DI.Y, DI.PSI] = step * (vx * cs - vy * sn)
    A[:, DI.Y, DI.VX] = step * sn
    A[:, DI.Y, DI.VY] = step * cs
    A[:, DI.PSI, DI.VPSI] = step
    A[:, DI.S, DI.VX] = step * vx / speed
    A[:, DI.S, DI.VY] = step * vy / speed
    B = np.zeros((steps, 7, 2))
    B[:, DI.VX, DIU.UX] = step
    B[:, DI.VY, DIU.UY] = step
    B[:, DI.VPSI, DIU.UY] = step * gamma
    c = (
        x
        + step * stage_derivatives(x, controls, gamma)
        - np.einsum("kij,kj->ki", A, x)
        - np.einsum("kij,kj->ki", B, controls)
    )
    return A, B, c


def stage_derivatives(states: np.ndarray, controls: np.ndarray, gamma: float) -> np.ndarray:
    """(K, 7): f_2di at each of states (K, 7) under controls (K, 2), in one call of the model
    (each row of ``states.T`` holds one state across the stages)."""
    return np.reshape(double_integrator(states.T, controls.T, gamma), (7, len(states))).T


def rollout(x0: np.ndarray, controls: np.ndarray, step: float, gamma: float) -> np.ndarray:
    """States (K+1, 7) of the nonlinear Euler steps x_{k+1} = x_k + h f(x_k, u_k) from x0
    under controls (K, 2).

    A fixed-point pass over the whole trajectory at a time: the states become x0 followed by
    the running sums of h f(x_k, u_k), the model evaluated on all stages at once, until they
    no longer change. The running sums add in the order of the step-by-step recursion, so
    the fixed point is that recursion's result exactly; pass p makes the first p steps exact
    (at most K + 1 passes). f_2di reads psi, v_x, v_y and v_psi only, which the controls
    reach within two integrations, so the double integrator's rollout takes four passes
    (about a third of the time of 15 single steps)."""
    steps = controls.shape[0]
    states = np.tile(np.asarray(x0, dtype=float), (steps + 1, 1))
    terms = states.copy()  # x0, then the steps h f(x_k, u_k)
    for _ in range(steps + 1):
        terms[1:] = step * stage_derivatives(states[:-1], controls, gamma)
        new = np.cumsum(terms, axis=0)
        if np.array_equal(new, states):
            break
        states = new
    return states


def reference_lines(request: PlanRequest, sigma: np.ndarray):
    """(a_x, b_x, a_y, b_y), each (n,): p(s) ~ a + b s around s = sigma."""
    px, py, bx, by = request.reference_with_tangent(sigma)
    return px - bx * sigma, bx, py - by * sigma, by


def parabola_planes(coefficients: np.ndarray, mask: np.ndarray, x: np.ndarray, y: np.ndarray):
    """(g0, gx, gy), each (K, slots): mask p_o linearized at (x, y) (K,) per stage and slot.

    coefficients: (K, slots, 6) of p = c0 + c1 X + c2 Y + c3 X^2 + c4 X Y + c5 Y^2.
    """
    c0, c1, c2, c3, c4, c5 = np.moveaxis(coefficients, -1, 0)
    X, Y = x[:, None], y[:, None]
    value = c0 + c1 * X + c2 * Y + c3 * X * X + c4 * X * Y + c5 * Y * Y
    gx = c1 + 2 * c3 * X + c4 * Y
    gy = c2 + c4 * X + 2 * c5 * Y
    return mask * (value - gx * X - gy * Y), mask * gx, mask * gy
