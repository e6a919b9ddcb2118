"""The geometric tracking controller (controllers.stanley) against closed forms and the plant."""

from dataclasses import replace

import numpy as np
import pytest

from controllers.stanley import StanleyController, SteadyStateSteering, plan_curve
from nearlimit.planning import Plan
from sim.plant import Plant, S
from sim.tire import cornering_stiffness
from sim.vehicle import VehicleParams

VEHICLE = VehicleParams()
PERIOD = 0.01  # s


def _circle_plan(radius: float, speed: float, duration: float = 40.0) -> Plan:
    """A constant-speed plan on the circle of ``radius`` centred at (0, radius), from (0, 0)."""
    t = np.arange(0.0, duration + 1e-9, 0.2)
    angle = speed * t / radius
    return Plan(
        t=t, xy=np.column_stack([radius * np.sin(angle), radius * (1 - np.cos(angle))]),
        heading=angle, speed=np.full_like(t, speed), accel=np.zeros(len(t) - 1), sigma=speed * t,
        states=np.zeros((len(t), 0)), controls=np.zeros((len(t) - 1, 0)), model="path",
        success=True, status="test",
    )  # fmt: skip


def _drive(controller, plan: Plan, state: np.ndarray, steps: int):
    plant = Plant(VEHICLE)
    states, steers = [], []
    for k in range(steps):
        out = controller.step(state, plan, k * PERIOD)
        steers.append(out.inputs[-1])
        state = plant.step(state, out.inputs, round(PERIOD / 1e-3))
        states.append(state)
    return np.array(states), np.array(steers)


@pytest.mark.parametrize(
    ("radius", "speed"),
    [(40.0, 12.0), (20.0, 12.0), (100.0, 25.0)],  # 3.6, 7.2 (88 % of beta), 6.3 m/s^2
)
def test_stanley_on_a_circle_converges_under_5_cm_and_keeps_the_steering_rate(radius, speed):
    controller = StanleyController(VEHICLE, period=PERIOD)
    start = Plant(VEHICLE).rolling_state(speed, y=0.3)  # 0.3 m inside the circle
    states, steers = _drive(controller, _circle_plan(radius, speed), start, 2000)
    # Lateral error from the geometry (distance to the centre), not the controller's own.
    error = np.hypot(states[:, S.X], states[:, S.Y] - radius) - radius
    assert np.max(np.abs(error[-500:])) < 0.05
    assert states[-1, S.VX] == pytest.approx(speed, abs=0.2)
    rates = np.abs(np.diff(np.concatenate([[0.0], steers]))) / PERIOD
    assert np.max(rates) <= VEHICLE.max_steer_rate + 1e-9
    assert np.max(np.abs(steers)) <= VEHICLE.max_steer


def test_steady_state_steering_has_the_closed_form_understeer_gradient():
    steering = SteadyStateSteering(VEHICLE)
    front, rear = VEHICLE.static_axle_loads()
    c_front = 2 * cornering_stiffness(front / 2, VEHICLE.tire)  # 4.E25, per axle
    c_rear = 2 * cornering_stiffness(rear / 2, VEHICLE.tire)
    k_us = (
        VEHICLE.mass
        / VEHICLE.wheelbase
        * (VEHICLE.cg_to_rear / c_front - VEHICLE.cg_to_front / c_rear)
    )
    assert steering.understeer_gradient() == pytest.approx(k_us, rel=0.03)
    # In the linear range delta_ss = (L + K_us v^2) kappa, and it is odd in kappa.
    kappa, speed = 0.01, 8.0  # 0.64 m/s^2
    expected = (VEHICLE.wheelbase + k_us * speed**2) * kappa
    assert steering(kappa, speed) == pytest.approx(expected, rel=0.01)
    assert steering(-kappa, speed) == pytest.approx(-steering(kappa, speed), rel=1e-12)
    # Near the limit the axles need more slip than the linear law.
    assert steering(1 / 20, 12.0) - VEHICLE.wheelbase / 20 > k_us * 12.0**2 / 20


def test_steady_state_steering_matches_the_plant_on_a_circle():
    """The 9-DoF car settled on R = 40 m at 12 m/s (3.6 m/s^2) steers within 5 % of
    delta_ss: the feed-forward is the plant's own steady state, the feedback only trims."""
    controller = StanleyController(VEHICLE, period=PERIOD)
    start = Plant(VEHICLE).rolling_state(12.0)
    states, steers = _drive(controller, _circle_plan(40.0, 12.0), start, 2000)
    settled = float(np.mean(steers[-200:]))
    assert settled == pytest.approx(controller.steady_state(1 / 40, states[-1, S.VX]), rel=0.05)


def test_the_stanley_target_is_the_projection_of_the_cog_on_the_plan():
    controller = StanleyController(VEHICLE, period=PERIOD)
    plan = _circle_plan(40.0, 12.0)
    state = Plant(VEHICLE).rolling_state(12.0, y=0.4)
    out = controller.step(state, plan, 0.0)
    distance = np.hypot(*(state[[S.X, S.Y]] - out.target))
    assert distance == pytest.approx(abs(out.lateral_error), abs=1e-3)
    # 0.4 m inside the circle, up to the plan curve's 3 cm at its start (see the test below)
    assert out.lateral_error == pytest.approx(0.4, abs=0.05)


def test_plan_curve_passes_through_the_plan_and_continues_its_circle_behind_it():
    plan = _circle_plan(30.0, 10.0, duration=3.0)
    curve = plan_curve(plan)
    s, offset = curve.project(plan.xy)
    # Within 1 cm inside (the smoothing), 1.5 cm at the ends, where the lead-ins continue the
    # circle (2.5 cm when they continued straight).
    assert np.max(np.abs(offset[3:-3])) < 0.01 and np.max(np.abs(offset)) < 0.015
    assert np.all(np.diff(s) > 0)
    assert curve.curvature_at(s[len(s) // 2]) == pytest.approx(1 / 30, rel=0.05)
    # A car 2 m behind the plan's start, 0.1 m inside the circle, still projects on the
    # curve, on its lead-in, at its own offset from the circle.
    behind = -2.0 / 30
    point = (30.0 - 0.1) * np.array([np.sin(behind), -np.cos(behind)]) + [0.0, 30.0]
    behind_s, behind_offset = curve.project(point)
    assert 0 < behind_s < s[0] and behind_offset == pytest.approx(0.1, abs=0.01)


@pytest.mark.parametrize(("radius", "speed"), [(20.0, 12.5), (100.0, 28.0), (-40.0, 18.0)])
def test_plan_curve_has_the_plans_curvature_where_the_car_tracks_it(radius, speed):
    """The car is about 0.1 s into its plan when it tracks it (replanning every 0.1 s): there
    the curve's curvature, the feed-forward's input, is the circle's within 7 % (the
    smoothing spline's own error). Continued straight behind the plan's start, it was 5-67 %
    of the circle's at the plan's start and 0.1 s in (docs/design.md pitfall 43)."""
    t = np.arange(16) * 0.2
    angle = speed * t / radius
    plan = replace(
        _circle_plan(abs(radius), speed, duration=3.0),
        t=t, xy=np.column_stack([radius * np.sin(angle), radius * (1 - np.cos(angle))]),
        heading=angle, speed=np.full(16, speed), accel=np.zeros(15), sigma=speed * t,
        states=np.zeros((16, 0)), controls=np.zeros((15, 0)),
    )  # fmt: skip
    curve = plan_curve(plan)
    start, _ = curve.project(plan.xy[0])
    for ahead in (0.0, 0.1):  # s of travel into the plan
        kappa = curve.curvature_at(start + ahead * speed)
        assert kappa == pytest.approx(1 / radius, rel=0.07)


def test_a_plan_that_does_not_move_is_tracked_as_a_line_along_its_heading():
    t = np.linspace(0.0, 3.0, 16)
    plan = Plan(
        t=t, xy=np.tile([5.0, 2.0], (16, 1)), heading=np.full(16, np.pi / 2), speed=np.zeros(16),
        accel=np.zeros(15), sigma=np.zeros(16), states=np.zeros((16, 0)),
        controls=np.zeros((15, 0)), model="path", success=False, status="test",
    )  # fmt: skip
    curve = plan_curve(plan)
    _, offset = curve.project(np.array([4.0, 3.0]))  # 1 m to the left of a line heading +y
    assert offset == pytest.approx(1.0, abs=1e-6)


def test_an_absurdly_long_plan_is_tracked_as_a_line_not_sampled():
    plan = _circle_plan(30.0, 10.0, duration=3.0)
    broken = replace(plan, xy=plan.xy * 1e4)  # 300 km of "plan"
    curve = plan_curve(broken)
    assert curve.length < 20.0
    _, offset = curve.project(broken.xy[0] + np.array([0.0, 1.0]))
    assert offset == pytest.approx(1.0, abs=1e-6)
