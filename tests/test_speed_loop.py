"""The speed loop's friction-circle cap (docs/design.md, pitfall 2; pitfall 34 for its 1 m/s^2
of braking at the limit, pitfall 36 for the sliding front axle)."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from controllers.speed_loop import SpeedLoop, SpeedLoopGains, front_slip_angle
from sim.plant import N_STATES, S
from sim.tire import peak_slip_angle, pure_lateral
from sim.vehicle import GRAVITY, VehicleParams

GAINS = SpeedLoopGains()


class _Asks:
    """A plan that asks for ``accel`` m/s^2 at the car's own speed (no speed error)."""

    def __init__(self, speed: float, accel: float):
        self.speed, self.accel = speed, accel

    def sample(self, time):
        return np.zeros(2), 0.0, self.speed, self.accel


def _state(speed: float, lateral_accel: float) -> np.ndarray:
    state = np.zeros(N_STATES)
    state[S.VX] = speed
    state[S.YAW_RATE] = lateral_accel / speed
    return state


@given(
    mu=st.floats(0.3, 1.2),
    lateral_share=st.floats(0.0, 1.3),
    asked=st.floats(-15.0, 15.0),
)
def test_the_command_stays_in_the_friction_circle_but_for_a_little_braking(
    mu, lateral_share, asked
):
    """With lateral acceleration a_y = v_x r, the command is the asked one clipped to
    [-max(sqrt(L^2 - a_y^2), 1 m/s^2), sqrt(L^2 - a_y^2)], L = 0.95 mu g (0 under the root
    beyond the circle): drive never leaves the circle, and braking of 1 m/s^2 is always
    there, at the limit too."""
    limit = GAINS.friction_margin * mu * GRAVITY
    lateral = lateral_share * limit
    loop = SpeedLoop(VehicleParams(), mu)
    command, _ = loop.command(_state(20.0, lateral), _Asks(20.0, asked), 0.0)
    left = np.sqrt(max(limit**2 - lateral**2, 0.0))
    lowest = -max(left, GAINS.limit_braking)
    assert abs(command - np.clip(asked, lowest, left)) < 1e-9


def test_at_the_grip_limit_the_car_may_still_brake_a_little():
    """Cornering at the whole friction circle leaves no drive and 1 m/s^2 of braking."""
    mu = 0.7
    loop = SpeedLoop(VehicleParams(), mu)
    at_limit = _state(15.0, GAINS.friction_margin * mu * GRAVITY)
    braking, _ = loop.command(at_limit, _Asks(15.0, -8.0), 0.0)
    driving, _ = loop.command(at_limit, _Asks(15.0, 3.0), 0.0)
    assert abs(braking + GAINS.limit_braking) < 1e-9
    assert abs(driving) < 1e-6


@given(mu=st.floats(0.3, 1.2), load=st.floats(1500.0, 6000.0))
def test_the_peak_slip_angle_is_where_the_lateral_force_stops_rising(mu, load):
    """|F_y| at the returned angle is no less than 1 mrad and 10 mrad either side of it, and
    it is the force's maximum over a 1 mrad grid to within 0.01 %."""
    tire = VehicleParams().tire
    peak = peak_slip_angle(load, tire, mu)
    force = abs(float(pure_lateral(peak, load, tire, mu)))
    for step in (1e-3, 1e-2):
        for side in (-1.0, 1.0):
            assert force >= abs(float(pure_lateral(peak + side * step, load, tire, mu)))
    grid = np.arange(0.001, 1.0, 0.001)
    assert force >= np.abs(pure_lateral(grid, load, tire, mu)).max() * (1 - 1e-4)


def test_the_front_slip_angle_in_closed_form():
    """delta - atan((v_y + l_f r) / v_x): rolling straight it is the steering angle; in a
    steady kinematic turn (no slip at either axle) it is zero."""
    vehicle = VehicleParams()
    straight = _state(20.0, 0.0)
    assert abs(front_slip_angle(straight, 0.1, vehicle) - 0.1) < 1e-12
    radius, speed = 50.0, 10.0  # rear axle without slip: v_y = l_r r, delta = atan(L r / v_x)
    turning = _state(speed, speed**2 / radius)
    turning[S.VY] = vehicle.cg_to_rear * turning[S.YAW_RATE]
    steer = np.arctan(vehicle.wheelbase * turning[S.YAW_RATE] / speed)
    assert abs(front_slip_angle(turning, steer, vehicle)) < 1e-12


@given(
    mu=st.floats(0.3, 1.2),
    slip_share=st.floats(0.0, 3.0),
    lateral_share=st.floats(0.0, 1.0),
    asked=st.floats(-15.0, 15.0),
)
def test_a_front_axle_past_its_peak_counts_as_at_the_limit(mu, slip_share, lateral_share, asked):
    """Front slip beyond the tire's peak angle: the command is clipped to [-1 m/s^2, 0]
    whatever v_x r says (the car ploughs: steering wound on, little yaw); at or below the
    peak the friction circle on v_x r, as before."""
    loop = SpeedLoop(VehicleParams(), mu)
    limit = GAINS.friction_margin * mu * GRAVITY
    lateral = lateral_share * limit
    slip = slip_share * loop.front_peak_slip
    command, _ = loop.command(_state(15.0, lateral), _Asks(15.0, asked), 0.0, slip)
    if slip_share > 1.0:
        expected = np.clip(asked, -GAINS.limit_braking, 0.0)
    else:
        left = np.sqrt(max(limit**2 - lateral**2, 0.0))
        expected = np.clip(asked, -max(left, GAINS.limit_braking), left)
    assert abs(command - expected) < 1e-9
