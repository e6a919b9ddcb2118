"""The 9-DoF vehicle plant of the paper's section II, eqs. (1)-(6), compiled with CasADi.

Degrees of freedom: planar body motion (X, Y, yaw), roll, pitch and the four wheel spins.
Normal loads come from the static load plus the suspension forces that roll and pitch
produce (stiffness and damping per wheel), clipped at zero; tire forces are the combined-slip
Magic Formula of :mod:`sim.tire`, rotated by the front steering angle.

The dynamics are written once with numpy operations (:func:`dynamics`), turned into a CasADi
SX function, integrated with fixed-step RK4 (1 ms by default) and, where a C compiler is
available, JIT-compiled so that many steps run in one call.
"""

from __future__ import annotations

import functools
import logging
import os
import shutil
import tempfile
from dataclasses import dataclass
from enum import IntEnum

import casadi as ca
import numpy as np

from numerics.integrate import rk4_step
from numerics.symbolic import casadi_numpy
from sim.tire import combined_forces
from sim.vehicle import VehicleParams

logger = logging.getLogger(__name__)


class S(IntEnum):
    """Plant state indices. Speeds in the vehicle frame, angles in rad, rates in rad/s."""

    X = 0  # m, CoM position, ground frame
    Y = 1  # m
    PSI = 2  # rad, yaw
    VX = 3  # m/s, longitudinal speed (vehicle frame)
    VY = 4  # m/s, lateral speed (vehicle frame)
    YAW_RATE = 5  # rad/s
    ROLL = 6  # rad, theta, positive lifts the left side
    ROLL_RATE = 7  # rad/s
    PITCH = 8  # rad, phi, positive dips the nose
    PITCH_RATE = 9  # rad/s
    OMEGA_FL = 10  # rad/s, wheel spin, wheel 1
    OMEGA_FR = 11  # wheel 2
    OMEGA_RL = 12  # wheel 3
    OMEGA_RR = 13  # wheel 4


class U(IntEnum):
    """Plant input indices: drive torques (N m, signed), brake torques (N m, >= 0), steering."""

    DRIVE_FL = 0
    DRIVE_FR = 1
    DRIVE_RL = 2
    DRIVE_RR = 3
    BRAKE_FL = 4
    BRAKE_FR = 5
    BRAKE_RL = 6
    BRAKE_RR = 7
    STEER = 8  # rad, front wheel angle, positive turns left


N_STATES = len(S)
N_INPUTS = len(U)
WHEEL_SPINS = (S.OMEGA_FL, S.OMEGA_FR, S.OMEGA_RL, S.OMEGA_RR)
DRIVES = (U.DRIVE_FL, U.DRIVE_FR, U.DRIVE_RL, U.DRIVE_RR)
BRAKES = (U.BRAKE_FL, U.BRAKE_FR, U.BRAKE_RL, U.BRAKE_RR)

# Below this speed (m/s) the slip ratio and slip angle denominators are held at it, so the
# car starts from rest and stops without dividing by zero. 3 m/s keeps the wheel-spin time
# constant I_r v / (r_w^2 K_x) above 0.5 ms at twice the nominal load, inside RK4's 1 ms
# stability region (measured: no NaN over random inputs, tests/test_plant.py).
LOW_SPEED_GUARD = 3.0
# Wheel speed (rad/s) over which the brake torque fades in, tanh(omega / BRAKE_FADE): a brake
# resists rotation and never spins a stopped wheel backward.
BRAKE_FADE = 0.5

# Speed (m/s) over which tire forces fade in from a standstill.
STANDSTILL_FADE = 0.2

OUTPUT_NAMES = ("fz", "kappa", "alpha", "fx", "fy", "ax", "ay", "yaw_acc")


def dynamics(state, inputs, vehicle: VehicleParams, mu):
    """Time derivative of the plant state, paper eqs. (1)-(6), and the tire quantities.

    state: (14,) as :class:`S`; inputs: (9,) as :class:`U`; mu: road friction. Works on numpy
    arrays and CasADi SX. Returns (state_dot list of 14 expressions, outputs dict) where
    outputs holds, per wheel FL, FR, RL, RR: normal load ``fz`` (N), slip ratio ``kappa``,
    slip angle ``alpha`` (rad), forces ``fx``, ``fy`` in the vehicle frame (N); and the
    accelerations from tire forces ``ax`` = (sum Fx - F_aero) / M, ``ay`` = sum Fy / M (m/s^2)
    and ``yaw_acc`` (rad/s^2) of eq. (2a).
    """
    v = vehicle
    x_w, y_w = v.wheel_positions()
    psi, vx, vy, r = state[S.PSI], state[S.VX], state[S.VY], state[S.YAW_RATE]
    roll, roll_rate = state[S.ROLL], state[S.ROLL_RATE]
    pitch, pitch_rate = state[S.PITCH], state[S.PITCH_RATE]
    steer = inputs[U.STEER]
    f_static, r_static = v.static_axle_loads()
    static = (f_static / 2, f_static / 2, r_static / 2, r_static / 2)
    springs = (v.spring_front, v.spring_front, v.spring_rear, v.spring_rear)
    dampers = (v.damper_front, v.damper_front, v.damper_rear, v.damper_rear)
    rw = v.wheel_radius

    fz, kappa, alpha, fx_body, fy_body, spin_acc = [], [], [], [], [], []
    for i in range(4):
        # Suspension compression from roll and pitch (small angles): the body corner at
        # (x_i, y_i) moves up by y_i sin(theta) - x_i sin(phi).
        compression = -(y_w[i] * np.sin(roll) - x_w[i] * np.sin(pitch))
        compression_rate = -(
            y_w[i] * np.cos(roll) * roll_rate - x_w[i] * np.cos(pitch) * pitch_rate
        )
        load = np.maximum(static[i] + springs[i] * compression + dampers[i] * compression_rate, 0.0)
        # Wheel-centre velocity in the vehicle frame, then in the wheel frame.
        wvx = vx - r * y_w[i]
        wvy = vy + r * x_w[i]
        delta = steer if i < 2 else 0.0
        cos_d, sin_d = np.cos(delta), np.sin(delta)
        v_xw = wvx * cos_d + wvy * sin_d
        v_yw = -wvx * sin_d + wvy * cos_d
        omega = state[WHEEL_SPINS[i]]
        # Slip ratio, eq. (4): divided by the larger of r_w omega and V_xw, guarded at low speed.
        denominator = np.maximum(np.maximum(np.abs(rw * omega), np.abs(v_xw)), LOW_SPEED_GUARD)
        slip_ratio = (rw * omega - v_xw) / denominator
        # Slip angle, eqs. (5)-(6): angle between the wheel plane and its velocity.
        slip_angle = -np.arctan(v_yw / np.maximum(np.abs(v_xw), LOW_SPEED_GUARD))
        # The .tir describes a left-side tire; right-side wheels (FR, RR) run it mirrored, so
        # its conicity and ply-steer offsets cancel across the axle as on a real car.
        side = 1.0 if y_w[i] > 0 else -1.0
        f_xw, f_yw_side = combined_forces(slip_ratio, side * slip_angle, load, v.tire, mu)
        # At standstill the Magic Formula's offsets (S_Hx, S_Vy...) would push a parked car:
        # forces fade in over the first STANDSTILL_FADE m/s of wheel or ground speed.
        moving = np.maximum(np.abs(rw * omega), np.sqrt(v_xw**2 + v_yw**2))
        fade = np.tanh(moving / STANDSTILL_FADE)
        f_xw = fade * f_xw
        f_yw = fade * side * f_yw_side
        fz.append(load)
        kappa.append(slip_ratio)
        alpha.append(slip_angle)
        fx_body.append(f_xw * cos_d - f_yw * sin_d)
        fy_body.append(f_xw * sin_d + f_yw * cos_d)
        brake = inputs[BRAKES[i]] * np.tanh(omega / BRAKE_FADE)
        spin_acc.append((inputs[DRIVES[i]] - brake - rw * f_xw) / v.wheel_inertia)  # eq. (3)

    sum_fx = fx_body[0] + fx_body[1] + fx_body[2] + fx_body[3]
    sum_fy = fy_body[0] + fy_body[1] + fy_body[2] + fy_body[3]
    drag = 0.5 * v.air_density * v.drag_area * vx * np.abs(vx)
    ax = (sum_fx - drag) / v.mass
    ay = sum_fy / v.mass
    # Eq. (2a), written per wheel: I_z psi_dd = sum_i x_i F_yi - y_i F_xi.
    yaw_moment = sum(x_w[i] * fy_body[i] - y_w[i] * fx_body[i] for i in range(4))
    yaw_acc = yaw_moment / v.yaw_inertia
    # Eqs. (2b)-(2c): roll and pitch moments of the loads and of the tire forces at height Z.
    roll_moment = sum(y_w[i] * fz[i] for i in range(4)) + v.cg_height * sum_fy
    pitch_moment = sum(-x_w[i] * fz[i] for i in range(4)) - v.cg_height * sum_fx

    state_dot = [
        vx * np.cos(psi) - vy * np.sin(psi),  # eq. (1a)
        vx * np.sin(psi) + vy * np.cos(psi),  # eq. (1b)
        r,
        r * vy + ax,  # eq. (1c)
        -r * vx + ay,  # eq. (1d)
        yaw_acc,
        roll_rate,
        roll_moment / v.roll_inertia,
        pitch_rate,
        pitch_moment / v.pitch_inertia,
        *spin_acc,
    ]
    outputs = {
        "fz": fz,
        "kappa": kappa,
        "alpha": alpha,
        "fx": fx_body,
        "fy": fy_body,
        "ax": ax,
        "ay": ay,
        "yaw_acc": yaw_acc,
    }
    return state_dot, outputs


@dataclass(frozen=True)
class PlantOutputs:
    """Tire and load quantities at one instant. Arrays (4,) in wheel order FL, FR, RL, RR."""

    fz: np.ndarray  # N, normal loads
    kappa: np.ndarray  # slip ratios
    alpha: np.ndarray  # rad, slip angles (paper's sign)
    fx: np.ndarray  # N, longitudinal tire forces, vehicle frame
    fy: np.ndarray  # N, lateral tire forces, vehicle frame
    ax: float  # m/s^2, (sum Fx - F_aero) / M
    ay: float  # m/s^2, sum Fy / M
    yaw_acc: float  # rad/s^2, eq. (2a)


class PlantStateError(ValueError):
    """A plant state or input that is not finite, or has the wrong shape."""


@functools.cache
def _warn_no_compiler() -> None:
    """Say once per process that the plant falls back to CasADi's virtual machine."""
    logger.warning(
        "no C compiler (gcc or cc) found: the plant runs on CasADi's virtual machine, "
        "about 2x slower than compiled (install gcc to compile it)"
    )


def _jit_options() -> dict:
    """CasADi JIT through the system C compiler when one is present, else the SX virtual machine.

    Measured (``nearlimit bench``, README "The simulated car"): the compiled step runs about 2x
    faster than the virtual machine; -O1 compiles in 0.3 s and runs as fast as -O3.
    """
    if shutil.which("gcc") or shutil.which("cc"):
        return {
            "jit": True,
            "compiler": "shell",
            "jit_options": {
                "flags": ["-O1"],
                "verbose": False,
                "directory": tempfile.gettempdir() + os.sep,
            },
        }
    _warn_no_compiler()
    return {}


class Plant:
    """The 9-DoF car: fixed-step RK4 integration of :func:`dynamics`.

    ``dt`` is the integration step (s); ``block`` steps are fused into one compiled call
    (the controller period is typically ``block * dt``). ``hold_body=True`` freezes the body's
    position and velocities (the envelope identification measures the tire forces at a given
    body state once wheel slip and load transfer have settled). Holds the compiled functions and
    their evaluation buffers: build one Plant and step it many times, from one thread.
    """

    def __init__(
        self,
        vehicle: VehicleParams | None = None,
        mu: float = 1.0,
        dt: float = 1e-3,
        block: int = 10,
        jit: bool = True,
        hold_body: bool = False,
    ):
        if not (dt > 0 and np.isfinite(dt)):
            raise ValueError(f"plant step dt must be > 0, got {dt}")
        if not mu > 0:
            raise ValueError(f"road friction mu must be > 0, got {mu}")
        self.vehicle = vehicle or VehicleParams()
        self.mu = float(mu)
        self.dt = float(dt)
        self.block = int(block)
        x = ca.SX.sym("x", N_STATES)
        u = ca.SX.sym("u", N_INPUTS)
        m = ca.SX.sym("mu")
        with casadi_numpy():
            xdot, outs = dynamics(x, u, self.vehicle, m)
        if hold_body:
            # Body position and velocities frozen; wheels, roll and pitch still evolve.
            xdot = [0.0 if i <= S.YAW_RATE else xdot[i] for i in range(N_STATES)]
        out_exprs = [
            ca.vertcat(*v) if isinstance(v, list) else ca.vertcat(v) for v in outs.values()
        ]
        self._derivative = ca.Function("plant_dot", [x, u, m], [ca.vertcat(*xdot)])
        self._outputs = ca.Function(
            "plant_outputs", [x, u, m], out_exprs, ["x", "u", "mu"], list(OUTPUT_NAMES)
        )
        # One RK4 step as SX (compiled when a C compiler is present), folded block times.
        self._step_one = ca.Function(
            "plant_step",
            [x, u, m],
            [rk4_step(self._derivative, x, u, self.dt, m)],
            _jit_options() if jit else {},
        )
        # CasADi's buffer interface evaluates without Python-side conversions: the call
        # overhead drops from ~60 us to a few us (measured with ``nearlimit bench``).
        self._x_in = np.zeros(N_STATES)
        self._x_out = np.zeros(N_STATES)
        self._u_in = np.zeros(N_INPUTS * self.block)
        self._mu_in = np.full(self.block, self.mu)
        self._run_block = self._bind(self._step_one.fold(self.block))
        self._run_one = self._bind(self._step_one)

    def _bind(self, function: ca.Function):
        buffer, evaluate = function.buffer()
        buffer.set_arg(0, memoryview(self._x_in))
        buffer.set_arg(1, memoryview(self._u_in))
        buffer.set_arg(2, memoryview(self._mu_in))
        buffer.set_res(0, memoryview(self._x_out))
        return buffer, evaluate

    @staticmethod
    def _checked(array, size: int, what: str) -> np.ndarray:
        values = np.asarray(array, dtype=float)
        if values.shape != (size,):
            raise PlantStateError(f"plant {what} must have shape ({size},), got {values.shape}")
        if not np.all(np.isfinite(values)):
            bad = [i for i in range(size) if not np.isfinite(values[i])]
            names = [S(i).name if size == N_STATES else U(i).name for i in bad]
            raise PlantStateError(f"plant {what} is not finite at {names}")
        return values

    def derivative(self, state, inputs) -> np.ndarray:
        """d(state)/dt, (14,), for state (14,) and inputs (9,)."""
        x = self._checked(state, N_STATES, "state")
        u = self._checked(inputs, N_INPUTS, "inputs")
        return np.asarray(self._derivative(x, u, self.mu)).ravel()

    def outputs(self, state, inputs) -> PlantOutputs:
        """Loads, slips, tire forces and accelerations at ``state`` under ``inputs``."""
        x = self._checked(state, N_STATES, "state")
        u = self._checked(inputs, N_INPUTS, "inputs")
        values = self._outputs(x, u, self.mu)
        arrays = {n: np.asarray(vals).ravel() for n, vals in zip(OUTPUT_NAMES, values, strict=True)}
        return PlantOutputs(
            **{n: arrays[n] for n in ("fz", "kappa", "alpha", "fx", "fy")},
            ax=float(arrays["ax"][0]),
            ay=float(arrays["ay"][0]),
            yaw_acc=float(arrays["yaw_acc"][0]),
        )

    def step(self, state, inputs, n_steps: int = 1) -> np.ndarray:
        """State after ``n_steps`` RK4 steps of ``dt`` with ``inputs`` held, (14,).

        Raises :class:`PlantStateError` on a non-finite state or input, and when the
        integration itself produces a non-finite state.
        """
        x = self._checked(state, N_STATES, "state")
        u = self._checked(inputs, N_INPUTS, "inputs")
        blocks, rest = divmod(int(n_steps), self.block)
        self._u_in[:] = np.tile(u, self.block)
        self._x_out[:] = x
        for _, evaluate in [self._run_block] * blocks + [self._run_one] * rest:
            self._x_in[:] = self._x_out
            evaluate()
        result = self._x_out.copy()
        if not np.all(np.isfinite(result)):
            raise PlantStateError("plant integration produced a non-finite state")
        return result

    def rolling_state(
        self,
        speed: float,
        x: float = 0.0,
        y: float = 0.0,
        psi: float = 0.0,
        lateral_speed: float = 0.0,
    ) -> np.ndarray:
        """A physically consistent state: wheels rolling at the ground speed, suspension at rest."""
        state = np.zeros(N_STATES)
        state[S.X], state[S.Y], state[S.PSI] = x, y, psi
        state[S.VX], state[S.VY] = speed, lateral_speed
        state[list(WHEEL_SPINS)] = speed / self.vehicle.wheel_radius
        return state
