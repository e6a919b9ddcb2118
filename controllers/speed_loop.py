"""The speed loop every low-level controller shares, and the steering-law base class.

- Speed (:class:`SpeedLoop`): u = a_plan(t) (feed-forward) + PI on v_plan(t) - v_x, limited by a
  friction-circle cap (docs/design.md, pitfall 2): the commanded longitudinal acceleration may
  use only what the measured lateral acceleration v_x r leaves of the tire limit mu g; and a
  driven-axle cap (pitfall 48, :func:`driven_axle_accel_limit`): the rear axle, which carries
  all the drive force, may use only what its own share of the lateral force leaves of its
  load's grip. Turned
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
    driven_axle_cap: bool = True  # docs/design.md, pitfall 48 (same friction_margin)
    integral_limit: float = 2.0  # m, anti-windup bound on the speed integral


@dataclass(frozen=True)
class ControlOutput:
    """One controller step."""

    inputs: np.ndarray  # (9,) plant inputs
    accel_command: float  # m/s^2 after the friction-circle and driven-axle caps
    steer_rate: float  # rad/s, actually applied
    lateral_error: float  # m, the lateral error the steering law acted on
    speed_error: float  # m/s
    target: np.ndarray  # (2,) m, the point the steering law steers toward (see each law)


@dataclass
class SpeedLoop:
    """PI speed tracking with the plan's acceleration as feed-forward, the friction-circle and
    driven-axle caps and the drivetrain's torque split (module docstring)."""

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
        grip = g.friction_margin * self.mu  # the usable friction coefficient of both caps
        lateral = state[S.VX] * state[S.YAW_RATE]  # m/s^2, the measured lateral acceleration
        if g.friction_cap:
            limit = grip * GRAVITY
            available = np.sqrt(max(limit**2 - lateral**2, 0.0))
            command = float(np.clip(command, -max(available, g.limit_braking), available))
        if g.driven_axle_cap and command > 0.0:
            drag = self.drag_force(state) / self.vehicle.mass
            command = min(command, driven_axle_accel_limit(self.vehicle, grip, lateral, drag))
        return command, error

    def drag_force(self, state: np.ndarray) -> float:
        """The air drag, N, at the state's forward speed (signed with it)."""
        v = self.vehicle
        return 0.5 * v.air_density * v.drag_area * state[S.VX] * abs(state[S.VX])

    def torques(self, state: np.ndarray, accel: float) -> tuple[np.ndarray, np.ndarray]:
        """Wheel (drive (4,), brake (4,)) torques, N m, for a longitudinal acceleration command."""
        v = self.vehicle
        force = v.mass * accel + self.drag_force(state)
        omega = state[S.OMEGA_RL]
        if force >= 0:
            return split_torques(v, force * v.wheel_radius, 0.0, omega)
        return split_torques(v, 0.0, -force * v.wheel_radius, omega)


def driven_axle_accel_limit(
    vehicle: VehicleParams, grip: float, lateral_accel: float, drag_accel: float
) -> float:
    """The largest forward acceleration, m/s^2 (>= 0), at which the rear (driven) axle stays
    within its friction circle (docs/design.md, pitfall 48).

    Quasi-static forces of the single-track model: the rear axle carries the load
    F_z = m (g l_f + h a_x) / L (pitch transfer), its share of the lateral force
    F_y = m a_y l_f / L (the yaw moment in balance) and the whole drive force
    F_x = m (a_x + a_drag); the largest a_x with F_x^2 + F_y^2 <= (grip F_z)^2 is the larger
    root of a quadratic. ``grip``: the usable friction coefficient (margin times mu);
    ``lateral_accel`` (m/s^2, signed) and ``drag_accel`` (m/s^2, the air drag over the
    mass). 0 when the lateral share and the drag alone use the axle's grip at a_x = 0.
    """
    wheelbase = vehicle.wheelbase
    lever = vehicle.cg_to_front / wheelbase  # rear share of weight and of lateral force
    rise = vehicle.cg_height / wheelbase  # rear load per unit of a_x, as a share of m
    lateral = lever * lateral_accel
    # (a + d)^2 + y^2 = grip^2 (lever g + rise a)^2, as A a^2 + 2 B a + C = 0
    quad = 1.0 - (grip * rise) ** 2
    half_linear = drag_accel - grip**2 * rise * lever * GRAVITY
    constant = drag_accel**2 + lateral**2 - (grip * lever * GRAVITY) ** 2
    if constant >= 0.0:  # over the axle's grip without drive: no drive at all (the load
        return 0.0  # that accelerating moves onto the axle is not counted on)
    discriminant = half_linear**2 - quad * constant
    return max((-half_linear + np.sqrt(discriminant)) / quad, 0.0)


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
