"""Planning models against hand-derived motion; numpy and CasADi evaluations agree."""

import casadi as ca
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from nearlimit.models import (
    KB,
    PM,
    TURNING_SPEED_FLOOR,
    bicycle_acceleration,
    bicycle_slip,
    double_integrator,
    kinematic_bicycle,
    point_mass,
    point_mass_step,
)
from nearlimit.planning import DI
from numerics.integrate import euler_step, rk4_step
from numerics.symbolic import casadi_numpy

LF, LR = 1.156, 1.423


def _integrate(f, state, control, duration, step, *params):
    x = np.array(state, dtype=float)
    count = int(np.ceil(duration / step))
    for _ in range(count):
        x = rk4_step(f, x, np.asarray(control, dtype=float), duration / count, *params)
    return x


def test_double_integrator_straight_line_at_constant_speed():
    x = _integrate(
        double_integrator, [1.0, 2.0, 0.5, 12.0, 0.0, 0.0, 0.0], [0.0, 0.0], 3.0, 0.01, 0.56
    )
    assert x[DI.X] == pytest.approx(1 + 36 * np.cos(0.5))
    assert x[DI.Y] == pytest.approx(2 + 36 * np.sin(0.5))
    assert x[DI.S] == pytest.approx(36.0)
    assert x[DI.VX] == pytest.approx(12.0)


def test_double_integrator_circle_at_constant_yaw_rate():
    speed, rate = 10.0, 0.5  # radius 20 m
    x = _integrate(
        double_integrator, [0, 0, 0, speed, 0, rate, 0], [0.0, 0.0], np.pi / rate, 0.001, 0.56
    )
    # Half a turn: the car is 2R to the left, heading backwards.
    assert x[DI.X] == pytest.approx(0.0, abs=1e-6)
    assert x[DI.Y] == pytest.approx(2 * speed / rate, rel=1e-6)
    assert x[DI.PSI] == pytest.approx(np.pi)


def test_double_integrator_couples_yaw_to_lateral_acceleration():
    dx = double_integrator(np.zeros(7), np.array([1.5, 2.0]), 0.56)
    assert dx[DI.VX] == 1.5 and dx[DI.VY] == 2.0
    assert dx[DI.VPSI] == pytest.approx(0.56 * 2.0)


def test_double_integrator_arc_length_rate_is_speed():
    dx = double_integrator(np.array([0, 0, 0.3, 3.0, 4.0, 0, 0]), np.zeros(2), 0.56)
    assert dx[DI.S] == pytest.approx(5.0)


@pytest.mark.parametrize("delta", [0.01, 0.03, -0.02])
def test_bicycle_steady_state_turning_radius(delta):
    speed = 8.0
    dx = kinematic_bicycle(np.array([0, 0, 0, speed, 0]), np.array([0.0, delta]), LF, LR)
    radius = speed / dx[KB.PSI]
    assert radius == pytest.approx((LF + LR) / np.tan(delta), rel=2e-3)


def test_bicycle_slip_is_the_papers_beta():
    assert bicycle_slip(0.1, LF, LR) == pytest.approx(LR / (LF + LR) * np.tan(0.1))


def test_bicycle_accelerates_along_its_heading():
    x = _integrate(kinematic_bicycle, [0, 0, 0, 5.0, 0], [2.0, 0.0], 2.0, 0.01, LF, LR)
    assert x[KB.V] == pytest.approx(9.0)
    assert x[KB.X] == pytest.approx(5 * 2 + 0.5 * 2 * 4)
    assert x[KB.S] == pytest.approx(x[KB.X])


@given(speed=st.floats(2.0, 40.0), delta=st.floats(-0.5, 0.5).filter(lambda d: abs(d) > 1e-3))
def test_bicycle_acceleration_is_that_of_the_circle_it_drives(speed, delta):
    """Steady steering at a constant speed: the bicycle drives a circle (its positions after
    a quarter turn give the radius R); the normal acceleration is v^2 / R, along it 0."""
    rate = kinematic_bicycle(np.array([0, 0, 0, speed, 0]), np.array([0.0, delta]), LF, LR)[KB.PSI]
    start, end = np.zeros(5), np.zeros(5)
    start[KB.V] = speed
    quarter = 0.5 * np.pi / abs(rate)
    end = _integrate(kinematic_bicycle, start, [0.0, delta], quarter, quarter / 500, LF, LR)
    chord = np.hypot(end[KB.X], end[KB.Y])  # a quarter of a circle: chord R sqrt(2)
    along, across = bicycle_acceleration(start, np.array([1.5, delta]), LF, LR)
    assert along == 1.5
    assert across == pytest.approx(np.sign(delta) * speed**2 / (chord / np.sqrt(2)), rel=1e-6)


@pytest.mark.parametrize(("speed", "normal"), [(10.0, 5.0), (25.0, 8.0), (2.0, -3.0)])
def test_point_mass_circles_at_the_radius_its_normal_acceleration_gives(speed, normal):
    """Constant a_n at constant speed: a circle of radius (v^2 + v_f^2) / a_n, which is
    v^2 / a_n to within (v_f / v)^2 (module docstring), run half round."""
    radius = (speed**2 + TURNING_SPEED_FLOOR**2) / abs(normal)
    duration = np.pi * radius / speed
    x = _integrate(point_mass, [0, 0, 0, speed, 0], [0.0, normal], duration, 0.001)
    assert x[PM.X] == pytest.approx(0.0, abs=1e-6 * radius)
    assert x[PM.Y] == pytest.approx(np.sign(normal) * 2 * radius, rel=1e-6)
    assert x[PM.COURSE] == pytest.approx(np.sign(normal) * np.pi, rel=1e-6)
    assert x[PM.S] == pytest.approx(np.pi * radius, rel=1e-9)


def test_point_mass_midpoint_steps_stay_on_the_circle_the_euler_steps_leave():
    """A 3 s plan on R = 20 m at 12.5 m/s, h = 0.2 s: each midpoint step moves along the
    chord's own direction, so its points stay within 2.5 cm of the circle (each chord is
    R (omega h)^3 / 24 too long); the Euler steps of eq. (11b) move along the course at the
    step's start and end 1.2 m outside it. The course and the arc length are exact."""
    speed, normal, step = 12.5, 7.8, 0.2
    radius = (speed**2 + TURNING_SPEED_FLOOR**2) / normal
    midpoint = euler = np.array([0.0, 0.0, 0.0, speed, 0.0])
    for _ in range(15):
        midpoint = point_mass_step(midpoint, np.array([0.0, normal]), step)
        euler = euler + step * point_mass(euler, np.array([0.0, normal]))
    assert np.hypot(midpoint[PM.X], midpoint[PM.Y] - radius) - radius == pytest.approx(0, abs=0.025)
    assert np.hypot(euler[PM.X], euler[PM.Y] - radius) - radius > 1.0
    assert midpoint[PM.COURSE] == pytest.approx(3.0 * speed / radius, rel=1e-12)
    assert midpoint[PM.S] == pytest.approx(3.0 * speed, rel=1e-12)


def test_point_mass_midpoint_step_is_second_order():
    """Halving h quarters the one-step error against RK4 at 1 ms (an independent integrator),
    accelerating and turning from near the turning floor's speed."""
    state, control = np.array([1.0, -2.0, 0.3, 3.0, 0.0]), np.array([2.0, 6.0])
    errors = []
    for step in (0.2, 0.1):
        exact = _integrate(point_mass, state, control, step, 0.001)
        errors.append(np.max(np.abs(point_mass_step(state, control, step) - exact)))
    assert errors[0] / errors[1] == pytest.approx(8.0, rel=0.15)  # local error O(h^3)


def test_point_mass_accelerates_along_its_course():
    x = _integrate(point_mass, [1.0, 2.0, 0.5, 5.0, 0], [2.0, 0.0], 2.0, 0.01)
    assert x[PM.V] == pytest.approx(9.0)
    assert x[PM.X] == pytest.approx(1 + 14 * np.cos(0.5))
    assert x[PM.Y] == pytest.approx(2 + 14 * np.sin(0.5))
    assert x[PM.S] == pytest.approx(14.0)


@given(
    speed=st.floats(3.0, 45.0),
    course=st.floats(-3.0, 3.0),
    control=st.tuples(st.floats(-10, 10), st.floats(-10, 10)),
)
def test_point_mass_world_acceleration_is_its_control(speed, course, control):
    """d/dt of the world velocity (v cos chi, v sin chi) is a_t t + a_n n scaled across by
    v^2 / (v^2 + v_f^2): the controls are the motion's own acceleration, which eq. (7)'s are
    not (its body turns at v_psi whatever u is)."""
    dx = point_mass(np.array([0.0, 0.0, course, speed, 0.0]), np.array(control))
    tangent = np.array([np.cos(course), np.sin(course)])
    normal = np.array([-np.sin(course), np.cos(course)])
    acceleration = dx[PM.V] * tangent + speed * dx[PM.COURSE] * normal
    shrink = speed**2 / (speed**2 + TURNING_SPEED_FLOOR**2)
    expected = control[0] * tangent + shrink * control[1] * normal
    assert acceleration == pytest.approx(expected, abs=1e-12)


def test_euler_step_is_explicit_euler():
    state = np.array([0, 0, 0, 10.0, 0, 0, 0])
    nxt = euler_step(double_integrator, state, np.array([1.0, 0.0]), 0.2, 0.56)
    assert nxt[DI.X] == pytest.approx(2.0) and nxt[DI.VX] == pytest.approx(10.2)


@given(
    state=st.lists(st.floats(-20, 20), min_size=7, max_size=7),
    control=st.lists(st.floats(-10, 10), min_size=2, max_size=2),
)
def test_numpy_and_casadi_evaluations_agree(state, control):
    xs, us = ca.SX.sym("x", 7), ca.SX.sym("u", 2)
    with casadi_numpy():
        di = ca.Function("di", [xs, us], [double_integrator(xs, us, 0.56)])
    assert np.allclose(
        np.asarray(di(state, control)).ravel(),
        double_integrator(np.array(state), np.array(control), 0.56),
    )
    xb, ub = ca.SX.sym("x", 5), ca.SX.sym("u", 2)
    with casadi_numpy():
        kb = ca.Function("kb", [xb, ub], [kinematic_bicycle(xb, ub, LF, LR)])
    bicycle_state = np.array(state[:5])
    bicycle_control = np.array([control[0], np.clip(control[1], -0.6, 0.6)])
    assert np.allclose(
        np.asarray(kb(bicycle_state, bicycle_control)).ravel(),
        kinematic_bicycle(bicycle_state, bicycle_control, LF, LR),
    )
    with casadi_numpy():
        pm = ca.Function("pm", [xb, ub], [point_mass(xb, ub)])
    assert np.allclose(
        np.asarray(pm(bicycle_state, control)).ravel(), point_mass(bicycle_state, np.array(control))
    )


def test_casadi_numpy_mode_is_scoped():
    """Importing the project and building with it leaves a user's CasADi numpy mode alone."""
    before = ca.GlobalOptions.getNumpyMode()
    with casadi_numpy():
        assert ca.GlobalOptions.getNumpyMode() == 1
    assert ca.GlobalOptions.getNumpyMode() == before
