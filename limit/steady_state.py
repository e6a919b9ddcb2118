"""The plant's quasi-steady states at a given speed and acceleration, and the largest one.

A quasi-steady state of the 9-DoF plant (:func:`sim.plant.dynamics`) at speed V (m/s) with
path-frame acceleration (a_t, a_n) (m/s^2: tangential dV/dt and normal V^2 kappa):

- the body's velocity keeps its direction relative to the car: sideslip beta constant, so
  dv_x/dt = a_t cos(beta), dv_y/dt = a_t sin(beta), and the yaw rate is r = a_n / V;
- yaw, roll and pitch in moment balance: zero yaw, roll and pitch accelerations, roll and
  pitch at rest (the load transfer through the suspension fully developed);
- slip ratios constant: every wheel spin grows with the speed, d(omega_i)/dt = omega_i a_t / V;
- every tire on the rising side of its force curves, as a car held by its controller drives:
  dF_y/d(alpha) >= 0 and dF_x/d(kappa) >= 0 at each wheel's combined slip and load (past a
  peak the plant slides: a car sliding sideways decelerates, and an unconstrained maximum
  finds those states, which no closed loop holds);
- the body's sideslip within ``_MAX_DRIFT`` = 0.15 rad of the kinematic sideslip l_r kappa
  (rolling without slip angles): this tire's lateral force peaks late (alpha near 0.26 rad),
  so without the bound the maximum of a braking turn is a drift at 12 degrees of sideslip
  with countersteer, a steady state a tracking controller does not hold; the limit-cornering
  states stay within it (measured: 0.11-0.13 rad at the pure-lateral limit, 18-45 m/s);
- the inputs as the drivetrain gives them (:func:`sim.vehicle.split_torques`): rear drive
  through an open differential (equal torques), at most ``max_drive_torque`` and
  ``max_power`` / omega_RL; or brakes split ``brake_front_share`` front / rest rear, up to the
  front wheels' ``max_brake_torque``; never both at once (as the speed loop drives the car);
  steering within ``max_steer``.

These are the plant's own equations, built as CasADi expressions from the same
:func:`sim.plant.dynamics` the simulator compiles. :class:`SteadyStateSolver` maximises the
acceleration magnitude rho along a direction theta of the (a_t, a_n) plane, a_t = rho
cos(theta), a_n = rho sin(theta), subject to those equations (IPOPT). Solved once per
direction, the largest rho traces the boundary of the g-g-v diagram at that speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from numerics.symbolic import casadi_numpy
from sim.plant import N_INPUTS, N_STATES, WHEEL_SPINS, S, U, dynamics
from sim.tire import combined_forces
from sim.vehicle import VehicleParams

# Decision variables, in this order: rho (m/s^2), sideslip beta (rad), roll and pitch (rad),
# the four wheel spins as (1 + slip) V / r_w (slip dimensionless), steering (rad) and the
# longitudinal torque (kN m in total: drive in the drive problem, brake in the brake problem).
_N_VARIABLES = 10
_RHO, _BETA, _ROLL, _PITCH = 0, 1, 2, 3
_SLIPS = slice(4, 8)
_REAR_SLIPS = slice(6, 8)  # RL, RR: the driven wheels
_STEER = 8
TORQUE = 9  # the longitudinal torque's index in the decision vector
_KNM = 1e3  # N m per kN m: the torque variable's scale
_MAX_RHO = 30.0  # m/s^2, an upper bound far above any tire (3 g)
_MAX_SIDESLIP = 0.5  # rad
_MAX_DRIFT = 0.15  # rad, sideslip beyond the kinematic one (module docstring)
_MAX_BODY_ANGLE = 0.3  # rad, roll and pitch
_MAX_SLIP = 0.5  # wheel-speed excess over the ground speed, either way


@dataclass(frozen=True)
class SteadyState:
    """One quasi-steady state of the plant (module docstring)."""

    speed: float  # m/s, V
    tangential: float  # m/s^2, a_t = dV/dt
    normal: float  # m/s^2, a_n = V^2 kappa, positive turning left
    state: np.ndarray  # (14,) plant state as sim.plant.S (position and yaw zero)
    inputs: np.ndarray  # (9,) plant inputs as sim.plant.U
    converged: bool  # IPOPT reported success

    @property
    def magnitude(self) -> float:
        """|(a_t, a_n)|, m/s^2."""
        return float(np.hypot(self.tangential, self.normal))


def quasi_steady_residuals(state, inputs, speed, tangential, normal, vehicle, mu):
    """The plant's derivatives minus what a quasi-steady state needs (module docstring).

    state (14,), inputs (9,) as :mod:`sim.plant`; speed V (m/s), tangential and normal
    acceleration (m/s^2); numpy arrays or CasADi symbols. Returns 9 residuals: dv_x/dt and
    dv_y/dt (m/s^2), yaw, roll and pitch accelerations (rad/s^2) and the four wheel spin
    accelerations (rad/s^2); all zero at a quasi-steady state.
    """
    state_dot, _ = dynamics(state, inputs, vehicle, mu)
    vx, vy = state[S.VX], state[S.VY]
    spin_growth = [state_dot[i] - state[i] * tangential / speed for i in WHEEL_SPINS]
    return [
        state_dot[S.VX] - tangential * vx / speed,
        state_dot[S.VY] - tangential * vy / speed,
        state_dot[S.YAW_RATE],
        state_dot[S.ROLL_RATE],
        state_dot[S.PITCH_RATE],
        *spin_growth,
    ]


def tire_slopes(outputs: dict, vehicle: VehicleParams, mu):
    """Per wheel, dF_x/d(kappa) and dF_y/d(alpha) (N per unit slip, N/rad) of the combined-slip
    tire at the wheel's slip ratio, slip angle and load in the plant's ``outputs``
    (:func:`sim.plant.dynamics`; CasADi SX). Right-side wheels run the tire mirrored, which
    leaves the slopes' signs as they are. Returns (8,) SX: the four dF_x/d(kappa), then the
    four dF_y/d(alpha)."""
    kappa, alpha, load = ca.SX.sym("kappa"), ca.SX.sym("alpha"), ca.SX.sym("fz")
    with casadi_numpy():
        fx, fy = combined_forces(kappa, alpha, load, vehicle.tire, mu)
    slopes = ca.Function(
        "tire_slopes", [kappa, alpha, load], [ca.jacobian(fx, kappa), ca.jacobian(fy, alpha)]
    )
    _, y_w = vehicle.wheel_positions()
    per_wheel = []
    for i in range(4):
        side = 1.0 if y_w[i] > 0 else -1.0
        per_wheel.append(slopes(outputs["kappa"][i], side * outputs["alpha"][i], outputs["fz"][i]))
    return ca.vertcat(*[s[0] for s in per_wheel], *[s[1] for s in per_wheel])


def _plant_point(z, speed, theta, vehicle: VehicleParams, braking: bool):
    """Plant state (14 expressions) and inputs (9) for decision variables z at speed and
    direction theta (symbols or numbers)."""
    rho, beta = z[_RHO], z[_BETA]
    normal = rho * np.sin(theta)
    state = [0.0] * N_STATES
    state[S.VX] = speed * np.cos(beta)
    state[S.VY] = speed * np.sin(beta)
    state[S.YAW_RATE] = normal / speed
    state[S.ROLL] = z[_ROLL]
    state[S.PITCH] = z[_PITCH]
    for k, i in enumerate(WHEEL_SPINS):
        state[i] = (1.0 + z[_SLIPS][k]) * speed / vehicle.wheel_radius
    torque = z[TORQUE] * _KNM
    inputs = [0.0] * N_INPUTS
    if braking:
        front = torque * vehicle.brake_front_share / 2
        rear = torque * (1.0 - vehicle.brake_front_share) / 2
        inputs[U.BRAKE_FL], inputs[U.BRAKE_FR] = front, front
        inputs[U.BRAKE_RL], inputs[U.BRAKE_RR] = rear, rear
    else:
        inputs[U.DRIVE_RL], inputs[U.DRIVE_RR] = torque / 2, torque / 2
    inputs[U.STEER] = z[_STEER]
    return state, inputs


class SteadyStateSolver:
    """The largest quasi-steady acceleration along a direction, for one car and road.

    Two IPOPT problems are built once (driving, braking) with the speed V and the direction
    theta as parameters; :meth:`solve` re-solves them (docs: module docstring).
    """

    def __init__(self, vehicle: VehicleParams | None = None, mu: float = 1.0):
        if not mu > 0:
            raise ValueError(f"road friction mu must be > 0, got {mu}")
        self.vehicle = vehicle or VehicleParams()
        self.mu = float(mu)
        self._problems = {braking: self._build(braking) for braking in (False, True)}

    def _build(self, braking: bool):
        v = self.vehicle
        z = ca.SX.sym("z", _N_VARIABLES)
        p = ca.SX.sym("p", 2)  # speed, theta
        speed, theta = p[0], p[1]
        with casadi_numpy():
            state, inputs = _plant_point(z, speed, theta, v, braking)
            state_sx, inputs_sx = ca.vertcat(*state), ca.vertcat(*inputs)
            residuals = quasi_steady_residuals(
                state_sx,
                inputs_sx,
                speed,
                z[_RHO] * np.cos(theta),
                z[_RHO] * np.sin(theta),
                v,
                self.mu,
            )
            _, outputs = dynamics(state_sx, inputs_sx, v, self.mu)
            # Sideslip beyond the kinematic (rolling) sideslip l_r kappa, within the drift bound.
            kinematic = v.cg_to_rear * z[_RHO] * np.sin(theta) / speed**2
        drift = (z[_BETA] - kinematic) / _MAX_DRIFT
        torque = z[TORQUE] * _KNM
        # Rising side of every force curve, scaled to the tire's nominal load (N per unit slip).
        slopes = -tire_slopes(outputs, v, self.mu) / v.tire.fnomin
        constraints = [ca.vertcat(*residuals), slopes, drift - 1.0, -drift - 1.0]
        if not braking:
            # Power at the wheels as split_torques limits it: P / omega_RL.
            constraints.append((torque * state[S.OMEGA_RL] - v.max_power) / v.max_power)
        nlp = {"x": z, "p": p, "f": -z[_RHO], "g": ca.vertcat(*constraints)}
        options = {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.tol": 1e-9,
            "ipopt.max_iter": 300,
            "ipopt.sb": "yes",
        }
        solver = ca.nlpsol("quasi_steady", "ipopt", nlp, options)
        torque_cap = (
            2 * v.max_brake_torque / v.brake_front_share if braking else v.max_drive_torque
        ) / _KNM
        lower = np.full(_N_VARIABLES, -np.inf)
        upper = np.full(_N_VARIABLES, np.inf)
        lower[_RHO], upper[_RHO] = 0.0, _MAX_RHO
        lower[_BETA], upper[_BETA] = -_MAX_SIDESLIP, _MAX_SIDESLIP
        for i in (_ROLL, _PITCH):
            lower[i], upper[i] = -_MAX_BODY_ANGLE, _MAX_BODY_ANGLE
        lower[_SLIPS], upper[_SLIPS] = -_MAX_SLIP, _MAX_SLIP
        lower[_STEER], upper[_STEER] = -v.max_steer, v.max_steer
        lower[TORQUE], upper[TORQUE] = 0.0, torque_cap
        n_eq = len(residuals)
        g_upper = np.zeros(n_eq + 10 + (0 if braking else 1))
        return solver, lower, upper, n_eq, g_upper

    def solve(
        self,
        speed: float,
        theta: float,
        braking: bool,
        guess: np.ndarray | None = None,
        magnitude: float | None = None,
    ) -> tuple[SteadyState, np.ndarray]:
        """The largest quasi-steady acceleration at ``speed`` (m/s) along ``theta`` (rad, 0 =
        pure acceleration, pi/2 = pure left turn), driving or ``braking``; with ``magnitude``
        (m/s^2) the quasi-steady state at exactly that acceleration instead. ``guess`` is a
        decision vector (returned second, e.g. a neighbouring solve's) or None for
        :func:`cold_guess`."""
        solver, lower, upper, n_eq, g_upper = self._problems[braking]
        x0 = cold_guess(speed, theta, braking, self.vehicle) if guess is None else guess
        lower, upper = lower.copy(), upper.copy()
        if magnitude is not None:
            lower[_RHO] = upper[_RHO] = magnitude
        g_lower = np.concatenate([np.zeros(n_eq), np.full(len(g_upper) - n_eq, -np.inf)])
        result = solver(
            x0=np.clip(x0, lower, upper),
            p=[speed, theta],
            lbx=lower,
            ubx=upper,
            lbg=g_lower,
            ubg=g_upper,
        )
        z = np.asarray(result["x"]).ravel()
        state, inputs = _plant_point(z, speed, theta, self.vehicle, braking)
        point = SteadyState(
            speed=float(speed),
            tangential=float(z[_RHO] * np.cos(theta)),
            normal=float(z[_RHO] * np.sin(theta)),
            state=np.array(state, dtype=float),
            inputs=np.array(inputs, dtype=float),
            converged=bool(solver.stats()["success"]),
        )
        return point, z


def cold_guess(
    speed: float, theta: float, braking: bool, vehicle: VehicleParams, magnitude: float = 3.0
) -> np.ndarray:
    """A starting decision vector: ``magnitude`` m/s^2 along ``theta``, the kinematic
    (Ackermann) steering for its normal part, small slips of the driven or braked wheels."""
    z = np.zeros(_N_VARIABLES)
    z[_RHO] = magnitude
    normal = magnitude * np.sin(theta)
    z[_STEER] = np.clip(
        vehicle.wheelbase * normal / speed**2, -vehicle.max_steer, vehicle.max_steer
    )
    if braking:
        z[_SLIPS] = -0.03
        z[TORQUE] = 1.0
    else:
        z[_REAR_SLIPS] = 0.02
        z[TORQUE] = 0.5
    return z
