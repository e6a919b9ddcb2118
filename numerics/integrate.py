"""Fixed-step integrators of ``f(state, control, *params) -> d(state)/dt``.

They take any such ``f``: numpy functions, CasADi functions, or expressions of CasADi symbols.
"""

from __future__ import annotations


def euler_step(f, state, control, step: float, *params):
    """Explicit Euler: x + h f(x, u, *params) (the paper's discretization, eq. (11b))."""
    return state + step * f(state, control, *params)


def rk4_step(f, state, control, step: float, *params):
    """Classical Runge-Kutta step of ``f(x, u, *params)``."""
    k1 = f(state, control, *params)
    k2 = f(state + step / 2 * k1, control, *params)
    k3 = f(state + step / 2 * k2, control, *params)
    k4 = f(state + step * k3, control, *params)
    return state + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
