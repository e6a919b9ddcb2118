"""The planning models, written once for numpy arrays and CasADi symbols.

- :func:`double_integrator`: the paper's f_2di, eq. (7), plus s_dot = sqrt(v_x^2 + v_y^2),
  with u_psi = gamma u_y substituted.
- :func:`kinematic_bicycle`: the paper's section V baseline (from Kong et al. 2015), plus
  s_dot = v.
- :func:`point_mass`: the double integrator written in the frame of its own velocity, so
  that the envelope bounds the acceleration of the motion itself (docs/design.md,
  pitfall 29), plus s_dot = v; :func:`point_mass_step`, its discrete step (the explicit
  midpoint rule, docs/design.md pitfall 43).

Both return a list-free 1-d result: a numpy array for numpy input, a CasADi column for
symbolic input (via :func:`numerics.symbolic.vertcat`); CasADi must be in its numpy mode
(:func:`numerics.symbolic.casadi_numpy`) while they are called on symbols. The integrators of
:mod:`numerics.integrate` take any such ``f``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from nearlimit.planning import DI
from numerics.symbolic import vertcat


class DIU(IntEnum):
    """Double-integrator controls (u_psi = gamma u_y is not a free control)."""

    UX = 0  # m/s^2, longitudinal acceleration, vehicle frame
    UY = 1  # m/s^2, lateral acceleration, vehicle frame


class KB(IntEnum):
    """Kinematic-bicycle state plus the path coordinate."""

    X = 0  # m
    Y = 1  # m
    PSI = 2  # rad
    V = 3  # m/s, speed
    S = 4  # m, arc length along the reference, relative to s0


class KBU(IntEnum):
    """Kinematic-bicycle controls."""

    A = 0  # m/s^2, longitudinal acceleration
    DELTA = 1  # rad, front steering angle


def double_integrator(state, control, gamma: float):
    """f_2di of the paper, eq. (7), plus s_dot.

    state: (7,) [X, Y, psi, v_x, v_y, v_psi, s] (see :class:`~nearlimit.planning.DI`);
    control: (2,) [u_x, u_y] in m/s^2; gamma: rad/m, u_psi = gamma u_y.
    Returns d(state)/dt, (7,).
    """
    psi, vx, vy, vpsi = state[DI.PSI], state[DI.VX], state[DI.VY], state[DI.VPSI]
    ux, uy = control[DIU.UX], control[DIU.UY]
    return vertcat(
        vx * np.cos(psi) - vy * np.sin(psi),
        vx * np.sin(psi) + vy * np.cos(psi),
        vpsi,
        ux,
        uy,
        gamma * uy,
        np.sqrt(vx * vx + vy * vy),
    )


class PM(IntEnum):
    """Point-mass state plus the path coordinate (the velocity frame: no body, no sideslip)."""

    X = 0  # m
    Y = 1  # m
    COURSE = 2  # rad, direction of the velocity
    V = 3  # m/s, speed
    S = 4  # m, arc length along the reference, relative to s0


class PMU(IntEnum):
    """Point-mass controls: the acceleration along and across the velocity."""

    TANGENTIAL = 0  # m/s^2, along the velocity (the envelope's u_x)
    NORMAL = 1  # m/s^2, to the left of the velocity (the envelope's u_y)


TURNING_SPEED_FLOOR = 1.0  # m/s, below about this speed a normal acceleration turns the course less


def point_mass(state, control):
    """The double integrator d^2(X, Y)/dt^2 = a_t t + a_n n in its velocity frame, plus s_dot.

    state: (5,) [X, Y, chi, v, s] (:class:`PM`); control: (2,) [a_t, a_n] m/s^2 (:class:`PMU`).
    X_dot = v cos chi, Y_dot = v sin chi, v_dot = a_t and chi_dot = a_n v / (v^2 + v_f^2),
    which is a_n / v (the normal acceleration of a curve of curvature chi_dot / v) to within
    (v_f / v)^2, v_f = :data:`TURNING_SPEED_FLOOR`, and stays finite at standstill. Unlike
    eq. (7), whose body turns at v_psi whatever u is, the motion accelerates exactly by
    (a_t, a_n) (to that factor, from below), so an envelope on the controls bounds the tires'
    work. Returns d(state)/dt, (5,).
    """
    course, speed = state[PM.COURSE], state[PM.V]
    return vertcat(
        speed * np.cos(course),
        speed * np.sin(course),
        control[PMU.NORMAL] * speed / (speed * speed + TURNING_SPEED_FLOOR**2),
        control[PMU.TANGENTIAL],
        speed,
    )


def point_mass_step(state, control, step: float):
    """x_{k+1} of the point mass after ``step`` s under the held control: the explicit
    midpoint rule x_k + h f(x_k + (h/2) f(x_k, u_k), u_k) with f = :func:`point_mass`
    (docs/design.md pitfall 43). The explicit-Euler step of eq. (11b) moves the position along
    the course at the step's start, so a plan holding a curve of radius R at v leaves it by
    (h v)^2 / (2 R) per step (0.15 m at 12 m/s on R = 20 m, h = 0.2 s); the midpoint step's
    positions lie on the motion to O(h^3). state (5,) or (5, K) (numpy) or a CasADi column;
    control (2,) or (2, K)."""
    return state + point_mass_increment(state, control, step)


def point_mass_increment(state, control, step: float):
    """x_{k+1} - x_k of :func:`point_mass_step`, h f(x_k + (h/2) f(x_k, u_k), u_k)."""
    half = state + 0.5 * step * _shaped(point_mass(state, control), state)
    return step * _shaped(point_mass(half, control), state)


def _shaped(derivative, state):
    """A model's 1-d derivative in the shape of ``state`` (numpy), as it is for symbols."""
    return np.reshape(derivative, np.shape(state)) if isinstance(state, np.ndarray) else derivative


@dataclass(frozen=True)
class ModelIndices:
    """Where a model keeps what every plan reports: state rows and the longitudinal control."""

    x: int
    y: int
    heading: int  # the body's heading (bicycle, eq. 7) or the course (point mass)
    speed: int  # the longitudinal (eq. 7) or the whole speed
    s: int
    accel: int  # control row of the longitudinal acceleration


MODEL_INDICES: dict[str, ModelIndices] = {
    "double-integrator": ModelIndices(DI.X, DI.Y, DI.PSI, DI.VX, DI.S, DIU.UX),
    "kinematic-bicycle": ModelIndices(KB.X, KB.Y, KB.PSI, KB.V, KB.S, KBU.A),
    "point-mass": ModelIndices(PM.X, PM.Y, PM.COURSE, PM.V, PM.S, PMU.TANGENTIAL),
}


STANDSTILL_MODELS = frozenset({"point-mass", "kinematic-bicycle"})  # models whose planners
# keep v_{k+1} >= 0: their speed is signed (s_dot = v), and braking past a stop would plan
# them backwards


def model_state(state: np.ndarray, model: str) -> np.ndarray:
    """x(t0) (eq. 11c) in ``model``'s layout, with s = 0, from a request's state (6,) [X, Y,
    psi, v_x, v_y, v_psi] (:class:`~nearlimit.planning.DI`): eq. (7)'s as it is; the bicycle's
    with the whole speed; the point mass's with the course (the heading plus the sideslip)
    and the whole speed."""
    x = np.asarray(state, dtype=float)
    if model == "double-integrator":
        return np.concatenate([x, [0.0]])
    speed = np.hypot(x[DI.VX], x[DI.VY])
    if model == "point-mass":
        course = x[DI.PSI] + np.arctan2(x[DI.VY], x[DI.VX])
        return np.array([x[DI.X], x[DI.Y], course, speed, 0.0])
    return np.array([x[DI.X], x[DI.Y], x[DI.PSI], speed, 0.0])


def bicycle_slip(delta, cg_to_front: float, cg_to_rear: float):
    """beta = l_r / (l_f + l_r) tan(delta), the paper's side-slip term (section V)."""
    return cg_to_rear / (cg_to_front + cg_to_rear) * np.tan(delta)


def kinematic_bicycle(state, control, cg_to_front: float, cg_to_rear: float):
    """The paper's kinematic bicycle (section V) plus s_dot = v.

    state: (5,) [X, Y, psi, v, s] (:class:`KB`); control: (2,) [a (m/s^2), delta (rad)];
    l_f, l_r in m. Returns d(state)/dt, (5,).
    """
    psi, v = state[KB.PSI], state[KB.V]
    beta = bicycle_slip(control[KBU.DELTA], cg_to_front, cg_to_rear)
    slip_angle = np.arctan(beta)
    return vertcat(
        v * np.cos(psi + slip_angle),
        v * np.sin(psi + slip_angle),
        v / cg_to_rear * np.sin(slip_angle),
        control[KBU.A],
        v,
    )


def bicycle_acceleration(state, control, cg_to_front: float, cg_to_rear: float):
    """The kinematic bicycle's acceleration (a_t, a_n) at ``state``, m/s^2 (beyond the paper).

    state: (5,) (:class:`KB`), control: (2,) (:class:`KBU`). Along the velocity it is a; across
    it, the speed times the course rate: the course psi + beta_s turns at psi_dot =
    v sin(beta_s) / l_r while delta holds (beta_s = atan(l_r tan(delta) / (l_f + l_r))), so
    a_n = v^2 sin(beta_s) / l_r. Returns (2,), the envelope's (u_x, u_y) order.
    """
    speed = state[KB.V]
    slip_angle = np.arctan(bicycle_slip(control[KBU.DELTA], cg_to_front, cg_to_rear))
    return vertcat(control[KBU.A], speed * speed * np.sin(slip_angle) / cg_to_rear)
