"""Low-level control (paper section V): the speed loop every controller shares, and the
paper's look-ahead lateral PID.

- Speed (:class:`SpeedLoop`): u = a_plan(t) (feed-forward) + PI on v_plan(t) - v_x, limited by a
  friction-circle cap (DESIGN.md pitfall 2): the commanded longitudinal acceleration may use
  only what the measured lateral acceleration v_x r leaves of the tire limit mu g. Turned
  into wheel torques through the drivetrain (rear drive, 66/34 brakes, torque and power
  limits), with the air drag added to the drive force.
- Steering (:class:`PaperController`): the position predicted tau = 0.2 s ahead,
  X_hat = X + tau v_x cos(psi_hat), Y_hat = Y + tau v_x sin(psi_hat), psi_hat = psi + tau r / 2
  (the paper prints cos in Y_hat by a typo), is compared with the plan's position at t + tau;
  a PID on the lateral part of that error (along the car's left normal) gives the steering
  angle. Every controller's steering is rate-limited to 12 rad/s and bounded to the car's
  steering limit (:meth:`LowLevelController.step`).

Gains of the paper's controller were chosen by a sweep on the paper's path with the
real-time double-integrator planner (README "Closed loop"): the smallest proportional gain
that kept the lateral error below 0.5 m on the first half circle, derivative for damping, a
small integral. :mod:`sim.stanley` holds the geometric tracking controller.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from nearlimit.planning import Plan
from sim.plant import N_INPUTS, S
from sim.vehicle import GRAVITY, VehicleParams, split_torques


@dataclass(frozen=True)
class SpeedLoopGains:
    """Gains of the speed loop every controller shares (see module docstring)."""

    kp: float = 1.5  # (m/s^2) per (m/s)
    ki: float = 0.3  # (m/s^2) per m
    friction_margin: float = 0.95  # share of mu g the friction-circle cap allows
    friction_cap: bool = True  # DESIGN.md pitfall 2
    integral_limit: float = 2.0  # m, anti-windup bound on the speed integral


@dataclass(frozen=True)
class PaperControllerGains:
    """Gains of the paper's look-ahead lateral PID (see module docstring)."""

    look_ahead: float = 0.2  # s, tau
    lateral_kp: float = 0.5  # rad per m
    lateral_ki: float = 0.1  # rad per (m s)
    lateral_kd: float = 0.05  # rad per (m/s)
    integral_limit: float = 2.0  # m s, anti-windup bound on the lateral integral


@dataclass(frozen=True)
class ControlOutput:
    """One controller step."""

    inputs: np.ndarray  # (9,) plant inputs
    accel_command: float  # m/s^2 after the friction-circle cap
    steer_rate: float  # rad/s, actually applied
    lateral_error: float  # m, the lateral error the steering law acted on
    speed_error: float  # m/s
    target: np.ndarray  # (2,) m, the point the steering law steers toward (see each law)


@dataclass
class SpeedLoop:
    """PI speed tracking with the plan's acceleration as feed-forward, the friction-circle cap
    and the drivetrain's torque split (module docstring)."""

    vehicle: VehicleParams
    mu: float = 1.0
    period: float = 0.01  # s
    gains: SpeedLoopGains = field(default_factory=SpeedLoopGains)
    integral: float = 0.0  # m, integral of the speed error

    def reset(self) -> None:
        self.integral = 0.0

    def command(self, state: np.ndarray, plan: Plan, time: float) -> tuple[float, float]:
        """(capped acceleration command m/s^2, speed error m/s) from the plan at ``time``."""
        g = self.gains
        _, _, v_target, a_target = plan.sample(time)
        error = v_target - state[S.VX]
        self.integral = float(
            np.clip(self.integral + error * self.period, -g.integral_limit, g.integral_limit)
        )
        command = a_target + g.kp * error + g.ki * self.integral
        if g.friction_cap:
            limit = g.friction_margin * self.mu * GRAVITY
            lateral = state[S.VX] * state[S.YAW_RATE]
            available = np.sqrt(max(limit**2 - lateral**2, 0.0))
            command = float(np.clip(command, -max(available, 1.0), available))
        return command, error

    def torques(self, state: np.ndarray, accel: float) -> tuple[np.ndarray, np.ndarray]:
        """Wheel (drive (4,), brake (4,)) torques, N m, for a longitudinal acceleration command."""
        v = self.vehicle
        drag = 0.5 * v.air_density * v.drag_area * state[S.VX] * abs(state[S.VX])
        force = v.mass * accel + drag
        omega = state[S.OMEGA_RL]
        if force >= 0:
            return split_torques(v, force * v.wheel_radius, 0.0, omega)
        return split_torques(v, 0.0, -force * v.wheel_radius, omega)


class LowLevelController:
    """The speed loop plus a steering law (``lateral``), rate- and angle-limited.

    Subclasses set ``name`` and ``gains_type`` (the frozen dataclass of their steering
    gains) and implement ``lateral(state, plan, time) -> (steering angle wanted (rad),
    lateral error (m), target point (2,) m)`` and ``_reset_lateral()``. Call :meth:`step`
    every ``period`` s.
    """

    name = "base"
    gains_type: type  # set by each subclass

    def __init__(
        self,
        vehicle: VehicleParams,
        mu: float = 1.0,
        period: float = 0.01,  # s
        gains=None,  # an instance of gains_type (default: its defaults)
        speed: SpeedLoopGains | None = None,
    ):
        self.vehicle = vehicle
        self.mu = mu
        self.period = period
        self.gains = gains if gains is not None else self.gains_type()
        self.speed = SpeedLoop(vehicle, mu, period, speed or SpeedLoopGains())
        self.steer = 0.0  # rad, last commanded steering angle
        self._reset_lateral()

    def reset(self) -> None:
        self.speed.reset()
        self.steer = 0.0
        self._reset_lateral()

    def _reset_lateral(self) -> None:
        raise NotImplementedError

    def lateral(
        self, state: np.ndarray, plan: Plan, time: float
    ) -> tuple[float, float, np.ndarray]:
        raise NotImplementedError

    def step(self, state: np.ndarray, plan: Plan, time: float) -> ControlOutput:
        """Plant inputs (drive (4), brake (4), steering) for the next period."""
        accel, speed_error = self.speed.command(state, plan, time)
        steer_wanted, lateral_error, target = self.lateral(state, plan, time)
        v = self.vehicle
        steer_wanted = float(np.clip(steer_wanted, -v.max_steer, v.max_steer))
        max_change = v.max_steer_rate * self.period
        steer = self.steer + float(np.clip(steer_wanted - self.steer, -max_change, max_change))
        rate = (steer - self.steer) / self.period
        self.steer = steer
        drive, brake = self.speed.torques(state, accel)
        inputs = np.zeros(N_INPUTS)
        inputs[:4], inputs[4:8], inputs[8] = drive, brake, steer
        return ControlOutput(inputs, accel, rate, lateral_error, speed_error, target)


class PaperController(LowLevelController):
    """The paper's low-level controller: the speed loop and the look-ahead lateral PID."""

    name = "paper"
    gains_type = PaperControllerGains

    def _reset_lateral(self) -> None:
        self.lateral_integral = 0.0
        self.last_lateral_error: float | None = None

    def lateral(
        self, state: np.ndarray, plan: Plan, time: float
    ) -> tuple[float, float, np.ndarray]:
        """(steering angle before rate limiting, look-ahead lateral error, the plan's position
        at t + tau), paper section V."""
        g = self.gains
        tau = g.look_ahead
        psi_hat = state[S.PSI] + tau * state[S.YAW_RATE] / 2
        predicted = np.array(
            [
                state[S.X] + tau * state[S.VX] * np.cos(psi_hat),
                state[S.Y] + tau * state[S.VX] * np.sin(psi_hat),
            ]
        )
        target, _, _, _ = plan.sample(time + tau)
        normal = np.array([-np.sin(psi_hat), np.cos(psi_hat)])
        error = float((target - predicted) @ normal)
        self.lateral_integral = float(
            np.clip(
                self.lateral_integral + error * self.period, -g.integral_limit, g.integral_limit
            )
        )
        last = self.last_lateral_error
        rate = 0.0 if last is None else (error - last) / self.period
        self.last_lateral_error = error
        steer = g.lateral_kp * error + g.lateral_ki * self.lateral_integral + g.lateral_kd * rate
        return steer, error, target
