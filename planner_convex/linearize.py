"""Linearizations the SCP needs, as plain numpy (the models themselves are nearlimit.models).

- :class:`ConvexModel`: what the subproblem needs to know of a planning model, for the
  double integrator of eq. (7) (:data:`DOUBLE_INTEGRATOR`) and the point mass in its velocity
  frame (:data:`POINT_MASS`, :func:`nearlimit.models.point_mass`).
- :func:`step_jacobians`: the model's discrete step, x+ ~ A x + B u + c around
  (x_bar, u_bar): the explicit-Euler step of eq. (11b), x+ = x + h f(x, u), for the double
  integrator, the midpoint step for the point mass (:func:`nearlimit.models.point_mass_step`).
- :func:`reference_lines`: p(s) ~ a + b s around s_bar, for p_X and p_Y.
- :func:`parabola_planes`: p_o(X, Y) ~ g0 + gx X + gy Y around (X_bar, Y_bar). The parabola is
  a concave function of position (p_o = eta_v - side eta - a xi^2 with a > 0), so its tangent
  plane lies above it everywhere: O_tol >= plane implies O_tol >= p_o. The linearized
  constraint is conservative (tests/test_planner_convex.py checks it).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from nearlimit.models import (
    DIU,
    MODEL_INDICES,
    PM,
    PMU,
    STANDSTILL_MODELS,
    TURNING_SPEED_FLOOR,
    ModelIndices,
    double_integrator,
    point_mass,
    point_mass_increment,
)
from nearlimit.planning import DI, PlanRequest

# Where the discrete step's Jacobians can be nonzero: A = I + h df/dx has these off-identity
# entries (row, column), B = h df/du these; every other entry of A - I and of B is exactly 0.
STATE_JACOBIAN_ENTRIES = (
    (DI.X, DI.PSI), (DI.X, DI.VX), (DI.X, DI.VY),
    (DI.Y, DI.PSI), (DI.Y, DI.VX), (DI.Y, DI.VY),
    (DI.PSI, DI.VPSI),
    (DI.S, DI.VX), (DI.S, DI.VY),
)  # fmt: skip
CONTROL_JACOBIAN_ENTRIES = ((DI.VX, DIU.UX), (DI.VY, DIU.UY), (DI.VPSI, DIU.UY))
POINT_MASS_STATE_ENTRIES = (
    (PM.X, PM.COURSE), (PM.X, PM.V),
    (PM.Y, PM.COURSE), (PM.Y, PM.V),
    (PM.COURSE, PM.V),
    (PM.S, PM.V),
)  # fmt: skip
# The point mass's midpoint step: the position, course and arc length see the half step's
# controls too.
POINT_MASS_CONTROL_ENTRIES = (
    (PM.X, PMU.TANGENTIAL), (PM.X, PMU.NORMAL),
    (PM.Y, PMU.TANGENTIAL), (PM.Y, PMU.NORMAL),
    (PM.COURSE, PMU.TANGENTIAL), (PM.COURSE, PMU.NORMAL),
    (PM.V, PMU.TANGENTIAL),
    (PM.S, PMU.TANGENTIAL),
)  # fmt: skip


@dataclass(frozen=True)
class ConvexModel:
    """A planning model as the SCP's subproblem sees it: its state rows and where its discrete
    step's Jacobians can be nonzero (``indices``: where it keeps the position, the arc length,
    the speed and the heading; ``standstill``: whether the subproblem keeps v >= 0,
    :data:`nearlimit.models.STANDSTILL_MODELS`)."""

    name: str  # the Plan's model, a key of nearlimit.models.MODEL_INDICES
    states: type[IntEnum]
    state_entries: tuple[tuple[int, int], ...]
    control_entries: tuple[tuple[int, int], ...]

    @property
    def nx(self) -> int:
        return len(self.states)

    @property
    def indices(self) -> ModelIndices:
        return MODEL_INDICES[self.name]

    @property
    def standstill(self) -> bool:
        return self.name in STANDSTILL_MODELS


DOUBLE_INTEGRATOR = ConvexModel(
    "double-integrator", DI, STATE_JACOBIAN_ENTRIES, CONTROL_JACOBIAN_ENTRIES
)
POINT_MASS = ConvexModel("point-mass", PM, POINT_MASS_STATE_ENTRIES, POINT_MASS_CONTROL_ENTRIES)
CONVEX_MODELS = {model.name: model for model in (DOUBLE_INTEGRATOR, POINT_MASS)}


def step_jacobians(
    states: np.ndarray,
    controls: np.ndarray,
    step: float,
    gamma: float,
    model: ConvexModel = DOUBLE_INTEGRATOR,
):
    """(A (K, n, n), B (K, n, 2), c (K, n)) of the model's discrete step (:func:`stage_increments`)
    around states (K+1, n) (the last one unused), controls (K, 2): x+ ~ A_k x + B_k u + c_k,
    exact at (x_k, u_k).
    Nonzero only at the identity and the model's ``state_entries`` and ``control_entries``."""
    steps = controls.shape[0]
    x = states[:steps]
    if model.name == "point-mass":
        A, B = _point_mass_jacobians(x, controls, step)
    else:
        A, B = _double_integrator_jacobians(x, step, gamma)
    c = (
        x
        + stage_increments(x, controls, step, gamma, model)
        - np.einsum("kij,kj->ki", A, x)
        - np.einsum("kij,kj->ki", B, controls)
    )
    return A, B, c


def _double_integrator_jacobians(x: np.ndarray, step: float, gamma: float):
    """(A, B) of eq. (7)'s Euler step at states x (K, 7)."""
    steps = len(x)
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
    return A, B


def _point_mass_jacobians(x: np.ndarray, controls: np.ndarray, step: float):
    """(A, B) of the point mass's midpoint step at states x (K, 5) under controls (K, 2):
    with the half step's course chi_m = chi + (h/2) a_n g(v) and speed v_m = v + (h/2) a_t,
    g(v) = v / (v^2 + v_f^2), the step is X+ = X + h v_m cos chi_m, Y+ = Y + h v_m sin chi_m,
    chi+ = chi + h a_n g(v_m), v+ = v + h a_t, s+ = s + h v_m."""
    steps, half = len(x), 0.5 * step
    course, speed = x[:, PM.COURSE], x[:, PM.V]
    tangential, normal = controls[:, PMU.TANGENTIAL], controls[:, PMU.NORMAL]
    floor = TURNING_SPEED_FLOOR**2

    def turning(v):  # g(v) and g'(v)
        denominator = v * v + floor
        return v / denominator, (floor - v * v) / denominator**2

    gain, gain_slope = turning(speed)
    mid_course = course + half * normal * gain
    mid_speed = speed + half * tangential
    mid_gain, mid_gain_slope = turning(mid_speed)
    cs, sn = np.cos(mid_course), np.sin(mid_course)
    course_by_speed = half * normal * gain_slope  # d chi_m / d v
    A = np.tile(np.eye(5), (steps, 1, 1))
    B = np.zeros((steps, 5, 2))
    for row, along, across in ((PM.X, cs, -sn), (PM.Y, sn, cs)):
        A[:, row, PM.COURSE] = step * mid_speed * across
        A[:, row, PM.V] = step * (along + mid_speed * across * course_by_speed)
        B[:, row, PMU.TANGENTIAL] = step * half * along
        B[:, row, PMU.NORMAL] = step * mid_speed * across * half * gain
    A[:, PM.COURSE, PM.V] = step * normal * mid_gain_slope
    A[:, PM.S, PM.V] = step
    B[:, PM.COURSE, PMU.TANGENTIAL] = step * normal * mid_gain_slope * half
    B[:, PM.COURSE, PMU.NORMAL] = step * mid_gain
    B[:, PM.V, PMU.TANGENTIAL] = step
    B[:, PM.S, PMU.TANGENTIAL] = step * half
    return A, B


def stage_increments(
    states: np.ndarray,
    controls: np.ndarray,
    step: float,
    gamma: float,
    model: ConvexModel = DOUBLE_INTEGRATOR,
) -> np.ndarray:
    """(K, n): x_{k+1} - x_k of the model's discrete step at each of states (K, n) under
    controls (K, 2): h f for the double integrator, the midpoint step for the point mass."""
    if model.name == "point-mass":
        return point_mass_increment(states.T, controls.T, step).T
    return step * stage_derivatives(states, controls, gamma, model)


def stage_derivatives(
    states: np.ndarray,
    controls: np.ndarray,
    gamma: float,
    model: ConvexModel = DOUBLE_INTEGRATOR,
) -> np.ndarray:
    """(K, n): f at each of states (K, n) under controls (K, 2), in one call of the model
    (each row of ``states.T`` holds one state across the stages)."""
    if model.name == "point-mass":
        derivatives = point_mass(states.T, controls.T)
    else:
        derivatives = double_integrator(states.T, controls.T, gamma)
    return np.reshape(derivatives, (model.nx, len(states))).T


def rollout(
    x0: np.ndarray,
    controls: np.ndarray,
    step: float,
    gamma: float,
    model: ConvexModel = DOUBLE_INTEGRATOR,
) -> np.ndarray:
    """States (K+1, n) of the model's nonlinear steps x_{k+1} = x_k + d(x_k, u_k) from x0
    under controls (K, 2) (d: :func:`stage_increments`).

    A fixed-point pass over the whole trajectory at a time: the states become x0 followed by
    the running sums of d(x_k, u_k), the model evaluated on all stages at once, until they
    no longer change. The running sums add in the order of the step-by-step recursion, so
    the fixed point is that recursion's result exactly; pass p makes the first p steps exact
    (at most K + 1 passes). f_2di reads psi, v_x, v_y and v_psi only, which the controls
    reach within two integrations, so the double integrator's rollout takes four passes
    (about a third of the time of 15 single steps); the point mass's f reads chi and v, as
    few."""
    steps = controls.shape[0]
    states = np.tile(np.asarray(x0, dtype=float), (steps + 1, 1))
    terms = states.copy()  # x0, then the increments d(x_k, u_k)
    for _ in range(steps + 1):
        terms[1:] = stage_increments(states[:-1], controls, step, gamma, model)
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
