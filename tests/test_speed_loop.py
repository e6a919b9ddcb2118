"""The speed loop's friction-circle cap (docs/design.md, pitfall 2; pitfall 34 for its 1 m/s^2
of braking at the limit) and its driven-axle cap (pitfall 48)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from scipy.optimize import brentq

from controllers.speed_loop import SpeedLoop, SpeedLoopGains, driven_axle_accel_limit
from controllers.stanley import StanleyController
from nearlimit.planning import Plan
from sim.plant import N_STATES, Plant, S
from sim.vehicle import GRAVITY, VehicleParams

GAINS = SpeedLoopGains()
CIRCLE_ONLY = SpeedLoopGains(driven_axle_cap=False)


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
    loop = SpeedLoop(VehicleParams(), mu, gains=CIRCLE_ONLY)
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


def _rear_axle_excess(vehicle: VehicleParams, grip: float, lateral: float, drag: float, accel):
    """|rear axle force| - grip * rear axle load, N per kg, from the forces written out."""
    wheelbase = vehicle.wheelbase
    load = (GRAVITY * vehicle.cg_to_front + vehicle.cg_height * accel) / wheelbase
    side = lateral * vehicle.cg_to_front / wheelbase
    return np.hypot(accel + drag, side) - grip * load


@given(
    grip=st.floats(0.3, 1.2),
    lateral_share=st.floats(0.0, 1.2),
    drag=st.floats(0.0, 1.0),
)
def test_the_driven_axle_limit_is_where_the_rear_axle_force_meets_its_grip(
    grip, lateral_share, drag
):
    """At the limit the rear axle's force (whole drive, its l_f / L share of m a_y) equals
    grip times its load with the pitch transfer, found by a root search on the forces; with
    no root above 0 the limit is 0."""
    vehicle = VehicleParams()
    lateral = lateral_share * grip * GRAVITY
    limit = driven_axle_accel_limit(vehicle, grip, lateral, drag)
    excess = lambda a: _rear_axle_excess(vehicle, grip, lateral, drag, a)  # noqa: E731
    assume(abs(excess(0.0)) > 1e-9)  # the step at the boundary: its own test below
    if excess(0.0) >= 0.0:
        assert limit == 0.0
        return
    reference = brentq(excess, 0.0, 50.0, xtol=1e-12)
    assert limit == pytest.approx(reference, abs=1e-9)


def test_the_driven_axle_limit_steps_to_zero_where_the_axle_is_at_its_grip_without_drive():
    """Just inside the boundary the limit is the root of the forces (the load that drive
    moves onto the axle makes room); just outside it there is no drive at all."""
    vehicle, grip, drag = VehicleParams(), 0.8, 0.0
    at_grip = grip * GRAVITY  # a_y whose rear share uses the rear axle's grip at a_x = 0
    inside = driven_axle_accel_limit(vehicle, grip, at_grip * (1.0 - 1e-6), drag)
    excess = lambda a: _rear_axle_excess(vehicle, grip, at_grip * (1.0 - 1e-6), drag, a)  # noqa: E731
    assert inside == pytest.approx(brentq(excess, 0.0, 50.0, xtol=1e-12), abs=1e-9)
    assert inside > 1.0
    assert driven_axle_accel_limit(vehicle, grip, at_grip * (1.0 + 1e-6), drag) == 0.0


def test_the_driven_axle_cap_lowers_drive_only():
    """Cornering at 5 m/s^2 on mu 0.7, 4 m/s^2 asked: the cap gives the driven-axle limit
    (below the friction circle's 4.2), and braking is untouched."""
    mu, vehicle = 0.7, VehicleParams()
    loop = SpeedLoop(vehicle, mu)
    state = _state(5.0, 5.0)
    driving, _ = loop.command(state, _Asks(5.0, 4.0), 0.0)
    drag = loop.drag_force(state) / vehicle.mass
    expected = driven_axle_accel_limit(vehicle, GAINS.friction_margin * mu, 5.0, drag)
    circle = np.sqrt((GAINS.friction_margin * mu * GRAVITY) ** 2 - 25.0)
    assert driving == pytest.approx(expected, abs=1e-12) and expected < circle - 1.0
    braking, _ = loop.command(state, _Asks(5.0, -3.0), 0.0)
    assert braking == pytest.approx(-3.0, abs=1e-12)


def _circle_plan(radius: float, speed: float, accel: float, duration: float = 4.0) -> Plan:
    t = np.linspace(0.0, duration, 401)
    arc = speed * t + 0.5 * accel * t**2
    angle = arc / radius
    xy = np.column_stack([radius * np.sin(angle), radius * (1.0 - np.cos(angle))])
    return Plan(
        t=t, xy=xy, heading=angle, speed=speed + accel * t, accel=np.full(400, accel),
        sigma=arc, states=np.zeros((401, 0)), controls=np.zeros((400, 0)), model="path",
        success=True, status="test",
    )  # fmt: skip


def _largest_sideslip(driven_axle_cap: bool) -> float:
    mu, vehicle = 0.7, VehicleParams()
    plant = Plant(vehicle, mu=mu)
    control = StanleyController(vehicle, mu, speed=SpeedLoopGains(driven_axle_cap=driven_axle_cap))
    plan = _circle_plan(10.0, 5.0, 4.0)
    state = plant.rolling_state(5.0)
    state[S.YAW_RATE] = 0.5
    largest = 0.0
    for k in range(300):
        state = plant.step(state, control.step(state, plan, k * 0.01).inputs, 10)
        largest = max(largest, abs(np.arctan2(state[S.VY], max(abs(state[S.VX]), 0.5))))
    return largest


def test_the_driven_axle_cap_keeps_the_plant_from_power_oversteer():
    """The plant on a 10 m circle from 5 m/s on mu 0.7, a plan asking for 4 m/s^2: with the
    friction circle alone the rear drive axle saturates and the car slides out within 3 s
    (sideslip 0.71 rad, past the 0.5 asserted; 0.7 counts as a spin); with the driven-axle cap
    it stays under 0.2 rad (0.16)."""
    assert _largest_sideslip(driven_axle_cap=False) > 0.5
    assert _largest_sideslip(driven_axle_cap=True) < 0.2
