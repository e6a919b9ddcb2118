"""The speed loop every low-level controller shares, and the steering-law base class.

- Speed (:class:`SpeedLoop`): u = a_plan(t) (feed-forward) + PI on v_plan(t) - v_x, limited by a
  friction-circle cap (docs/design.md, pitfall 2): the commanded longitudinal acceleration may
  use only what the measured lateral acceleration v_x r leaves of the tire limit mu g. Turned
  into wheel torques through the drivetrain (rear drive, 66/34 brakes, torque and power
  limits), with the air drag added to the drive force.
- Steering (:class:`LowLevelController`): a subclass's steering law, rate-limited to the car's
  12 rad/s and bounded to its steering limit (:meth:`LowLevelController.step`).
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
    friction_cap: bool = True  # docs/design.md, pitfall 2
    limit_braking: float = 1.0  # m/s^2, braking the cap always allows (pitfall 34)
    integral_limit: float = 2.0  # m, anti-windup bound on the speed integral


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
            command = float(np.clip(command, -max(available, g.limit_braking), available))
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
