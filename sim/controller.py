"""Low-level control (paper section V): PID speed tracking and a look-ahead lateral PID.

- Speed: u = a_plan(t) (feed-forward) + PID on v_plan(t) - v_x, limited by a friction-circle
  cap (DESIGN.md pitfall 2): the commanded longitudinal acceleration may use only what the
  measured lateral acceleration v_x r leaves of the tire limit mu g. Turned into wheel
  torques through the drivetrain (rear drive, 66/34 brakes, torque and power limits), with
  the air drag added to the drive force.
- Steering: the position predicted tau = 0.2 s ahead, X_hat = X + tau v_x cos(psi_hat),
  Y_hat = Y + tau v_x sin(psi_hat), psi_hat = psi + tau r / 2 (the paper prints cos in Y_hat
  by a typo), is compared with the plan's position at t + tau; a PID on the lateral part of
  that error (along the car's left normal) gives the steering angle, which is rate-limited
  to 12 rad/s and bounded to the car's steering limit.

Gains were chosen by a sweep on the paper's path with the real-time double-integrator
planner (README "Closed loop"): the smallest proportional gain that kept the lateral error
below 0.5 m on the first half circle, derivative for damping, a small integral.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from nearlimit.planning import Plan
from sim.plant import N_INPUTS, S
from sim.vehicle import GRAVITY, VehicleParams, split_torques


@dataclass(frozen=True)
class PaperControllerGains:
    """Gains of the paper's controller (see module docstring)."""

    look_ahead: float = 0.2  # s, tau
    speed_kp: float = 1.5  # (m/s^2) per (m/s)
    speed_ki: float = 0.3  # (m/s^2) per m
    lateral_kp: float = 0.5  # rad per m
    lateral_ki: float = 0.1  # rad per (m s)
    lateral_kd: float = 0.05  # rad per (m/s)
    friction_margin: float = 0.95  # share of mu g the friction-circle cap allows
    friction_cap: bool = True  # DESIGN.md pitfall 2
    integral_limit: float = 2.0  # anti-windup bound on each integral (m or m s)


@dataclass
class ControllerState:
    """What the controller remembers between calls."""

    steer: float = 0.0  # rad, last commanded steering angle
    speed_integral: float = 0.0
    lateral_integral: float = 0.0
    last_lateral_error: float | None = None


@dataclass(frozen=True)
class ControlOutput:
    """One controller step."""

    inputs: np.ndarray  # (9,) plant inputs
    accel_command: float  # m/s^2 after the friction-circle cap
    steer_rate: float  # rad/s, actually applied
    lateral_error: float  # m, look-ahead error the PID acted on
    speed_error: float  # m/s


@dataclass
class PaperController:
    """The paper's low-level controller. Call :meth:`step` every ``period`` seconds."""

    vehicle: VehicleParams
    mu: float = 1.0
    period: float = 0.01  # s
    gains: PaperControllerGains = field(default_factory=PaperControllerGains)
    memory: ControllerState = field(default_factory=ControllerState)

    name = "paper"

    def reset(self) -> None:
        self.memory = ControllerState()

    def longitudinal(self, state: np.ndarray, plan: Plan, time: float) -> tuple[float, float]:
        """(capped acceleration command, speed error) from the plan's speed and acceleration."""
        g, m = self.gains, self.memory
        _, _, v_target, a_target = plan.sample(time)
        error = v_target - state[S.VX]
        m.speed_integral = float(
            np.clip(m.speed_integral + error * self.period, -g.integral_limit, g.integral_limit)
        )
        command = a_target + g.speed_kp * error + g.speed_ki * m.speed_integral
        if g.friction_cap:
            limit = g.friction_margin * self.mu * GRAVITY
            lateral = state[S.VX] * state[S.YAW_RATE]
            available = np.sqrt(max(limit**2 - lateral**2, 0.0))
            command = float(np.clip(command, -max(available, 1.0), available))
        return command, error

    def torques(self, state: np.ndarray, accel: float) -> tuple[np.ndarray, np.ndarray]:
        """Wheel drive and brake torques for a longitudinal acceleration command."""
        v = self.vehicle
        drag = 0.5 * v.air_density * v.drag_area * state[S.VX] * abs(state[S.VX])
        force = v.mass * accel + drag
        omega = state[S.OMEGA_RL]
        if force >= 0:
            return split_torques(v, force * v.wheel_radius, 0.0, omega)
        return split_torques(v, 0.0, -force * v.wheel_radius, omega)

    def lateral(self, state: np.ndarray, plan: Plan, time: float) -> tuple[float, float]:
        """(steering angle before rate limiting, look-ahead lateral error), paper section V."""
        g, m = self.gains, self.memory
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
        m.lateral_integral = float(
            np.clip(m.lateral_integral + error * self.period, -g.integral_limit, g.integral_limit)
        )
        rate = 0.0 if m.last_lateral_error is None else (error - m.last_lateral_error) / self.period
        m.last_lateral_error = error
        return g.lateral_kp * error + g.lateral_ki * m.lateral_integral + g.lateral_kd * rate, error

    def step(self, state: np.ndarray, plan: Plan, time: float) -> ControlOutput:
        """Plant inputs for the next period."""
        accel, speed_error = self.longitudinal(state, plan, time)
        steer_wanted, lateral_error = self.lateral(state, plan, time)
        return self._finish(state, accel, speed_error, steer_wanted, lateral_error)

    def _finish(self, state, accel, speed_error, steer_wanted, lateral_error) -> ControlOutput:
        v = self.vehicle
        steer_wanted = float(np.clip(steer_wanted, -v.max_steer, v.max_steer))
        max_change = v.max_steer_rate * self.period
        steer = self.memory.steer + float(
            np.clip(steer_wanted - self.memory.steer, -max_change, max_change)
        )
        rate = (steer - self.memory.steer) / self.period
        self.memory.steer = steer
        drive, brake = self.torques(state, accel)
        inputs = np.zeros(N_INPUTS)
        inputs[:4], inputs[4:8], inputs[8] = drive, brake, steer
        return ControlOutput(inputs, accel, rate, lateral_error, speed_error)
