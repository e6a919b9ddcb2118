"""The car's g-g-v diagram (limit.steady_state, limit.compute, limit.ggv) and the limit lap
(limit.lap): against the compiled plant, closed forms and physical bounds."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from experiments.scenario import load_scenario
from limit.compute import DEFAULT_DIRECTIONS, boundary_at_speed
from limit.ggv import GGVDiagram, GGVError, shipped_ggv
from limit.lap import limit_lap
from limit.steady_state import SteadyStateSolver
from nearlimit.data_files import CACHE_ENV
from nearlimit.envelope import envelope_preset
from nearlimit.path import Arc, ReferencePath, Straight
from nearlimit.qss import qss_profile
from numerics.constants import GRAVITY
from sim.plant import WHEEL_SPINS, Plant, S, U
from sim.tire import combined_forces
from sim.vehicle import VehicleParams, drive_torque_limit

VEHICLE = VehicleParams()
GGV = shipped_ggv()
POINT_MASS_LATERAL = 0.99 * GRAVITY  # m/s^2, the tire's nominal peak coefficients (issue 15)
POINT_MASS_LONGITUDINAL = 1.21 * GRAVITY


@pytest.fixture(scope="module")
def solver():
    return SteadyStateSolver(VEHICLE)


@pytest.fixture(scope="module")
def plant():
    return Plant(VEHICLE)


@pytest.mark.parametrize(
    ("speed", "degrees", "braking"),
    [(18.3, 90, False), (20.0, 0, False), (30.0, 45, False), (20.0, 180, True), (25.0, 120, True)],
)
def test_a_limit_point_is_a_quasi_steady_state_of_the_compiled_plant(
    solver, plant, speed, degrees, braking
):
    """The compiled plant's own derivatives at the solved state: body acceleration as asked,
    no yaw, roll or pitch acceleration, wheels spinning up with the speed; the drivetrain's
    limits and every tire on the rising side of its curves (finite differences)."""
    point, _ = solver.solve(speed, np.radians(degrees), braking)
    assert point.converged
    x, u = point.state, point.inputs
    d = plant.derivative(x, u)
    v = np.hypot(x[S.VX], x[S.VY])
    assert v == pytest.approx(speed, rel=1e-12)
    assert d[S.VX] == pytest.approx(point.tangential * x[S.VX] / v, abs=1e-6)
    assert d[S.VY] == pytest.approx(point.tangential * x[S.VY] / v, abs=1e-6)
    assert x[S.YAW_RATE] * v == pytest.approx(point.normal, rel=1e-12)
    assert np.abs(d[[S.YAW_RATE, S.ROLL_RATE, S.PITCH_RATE]]).max() < 1e-6
    spins = list(WHEEL_SPINS)
    np.testing.assert_allclose(d[spins], x[spins] * point.tangential / speed, atol=1e-5)
    drive = u[U.DRIVE_RL] + u[U.DRIVE_RR]
    assert drive <= drive_torque_limit(VEHICLE, x[S.OMEGA_RL]) * (1 + 1e-6)
    assert abs(u[U.STEER]) <= VEHICLE.max_steer + 1e-9
    out = plant.outputs(x, u)
    side = np.array([1.0, -1.0, 1.0, -1.0])
    h = 1e-5
    fx = lambda k, a: combined_forces(k, side * a, out.fz, VEHICLE.tire)[0]  # noqa: E731
    fy = lambda k, a: combined_forces(k, side * a, out.fz, VEHICLE.tire)[1] * side  # noqa: E731
    k, a = out.kappa, out.alpha
    assert np.all((fx(k + h, a) - fx(k - h, a)) / (2 * h) > -1e-3 * VEHICLE.tire.fnomin)
    assert np.all((fy(k, a + h) - fy(k, a - h)) / (2 * h) > -1e-3 * VEHICLE.tire.fnomin)


@pytest.mark.parametrize("speed", [18.3, 29.0])  # R = 40 m and R = 100 m at the limit
def test_the_plant_held_on_a_circle_settles_at_the_diagrams_lateral_limit(solver, plant, speed):
    """The quasi-steady state at 99 % of the diagram's lateral limit, inputs held for 3 s on
    the compiled plant (RK4, 1 ms): speed and normal acceleration stay within 0.1 %."""
    target = 0.99 * GGV.steady_normal(speed)
    point, _ = solver.solve(speed, np.pi / 2, False, magnitude=target)
    assert point.converged
    x = point.state.copy()
    for _ in range(30):
        x = plant.step(x, point.inputs, 100)
    v = np.hypot(x[S.VX], x[S.VY])
    assert v == pytest.approx(speed, rel=1e-3)
    assert v * x[S.YAW_RATE] == pytest.approx(target, rel=1e-3)


def test_pure_lateral_limit_is_near_the_measured_circles_and_below_the_point_mass():
    """Issue 15 measured 8.2-8.4 m/s^2 held by the closed loop on R = 40 m and R = 100 m; the
    diagram is the car's, so at or a little above that, and below the point-mass bounds."""
    for speed in (18.3, 29.0):
        assert 8.2 <= GGV.steady_normal(speed) <= 8.4 * 1.03
        assert GGV.steady_normal(speed, side=-1.0) == pytest.approx(
            GGV.steady_normal(speed), rel=0.01
        )
    radii = np.asarray(GGV.radii)
    angles = np.asarray(GGV.directions)
    assert np.max(radii * np.abs(np.sin(angles))) < POINT_MASS_LATERAL
    for speed, row in zip(GGV.speeds, radii, strict=True):
        drag = 0.5 * VEHICLE.air_density * VEHICLE.drag_area * speed**2 / VEHICLE.mass
        tire_braking = np.max(-row * np.cos(angles)) - drag
        assert tire_braking < POINT_MASS_LONGITUDINAL


def test_the_shipped_diagram_is_what_the_code_computes(solver):
    """One speed of the shipped data recomputed from the plant."""
    angles = np.asarray(GGV.directions)
    assert len(angles) == DEFAULT_DIRECTIONS
    speed = 20.0
    row = GGV.speeds.index(speed)
    recomputed = [p.magnitude for p in boundary_at_speed(solver, speed, angles)]
    np.testing.assert_allclose(recomputed, GGV.radii[row], rtol=1e-6)


def test_limit_lap_on_a_circle_runs_at_the_steady_speed(tmp_path, monkeypatch):
    """Closed form: v = sqrt(a_n(v) R) with a_n the diagram's lateral limit at a_t = 0."""
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    radius = 40.0
    path = ReferencePath.from_segments([Arc(radius, 540.0)])
    steady = brentq(lambda v: v**2 / radius - GGV.steady_normal(v), 10.0, 30.0, xtol=1e-10)
    lap = limit_lap(path, 1.0, steady, GGV)
    assert lap.lap_time == pytest.approx(path.length / steady, rel=2e-3)


def test_limit_lap_on_a_straight_from_rest_is_the_time_under_the_traction_limit(
    tmp_path, monkeypatch
):
    """Closed form: dv/dt = a_t,max(v) integrated in time (scipy) to the end of the straight."""
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    length = 300.0
    path = ReferencePath.from_segments([Straight(length)])

    def motion(_, y):
        return [y[1], GGV.tangential_limits(y[1], 0.0)[1]]

    def arrived(_, y):
        return y[0] - length

    arrived.terminal = True
    ode = solve_ivp(motion, (0, 60), [0.0, 0.0], events=arrived, rtol=1e-9, atol=1e-9)
    lap = limit_lap(path, 1.0, 0.0, GGV)
    assert lap.lap_time == pytest.approx(ode.t_events[0][0], rel=2e-3)


def test_paper_lap_limit_lies_between_the_point_mass_and_the_inner_envelope(tmp_path, monkeypatch):
    """Issue 15's goal: above 28.8 s (1.3 g / 1.2 g point mass), at most the QSS lap under
    the identified envelope (34.0 s); cached: the second call reads the same lap back."""
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    scenario = load_scenario("paper-lap")
    lap = limit_lap(scenario.path, scenario.mu, scenario.start_speed)
    qss = qss_profile(scenario.path, envelope_preset("identified"), scenario.start_speed)
    assert 28.8 < lap.lap_time <= qss.lap_time
    assert not lap.top_speed_reached
    assert len(list((tmp_path / "limit_laps").glob("*.json"))) == 1
    again = limit_lap(scenario.path, scenario.mu, scenario.start_speed)
    assert again.lap_time == lap.lap_time
    np.testing.assert_array_equal(again.profile.speed, lap.profile.speed)


def test_a_ggv_file_round_trips_and_a_bad_one_names_the_field(tmp_path):
    file = tmp_path / "ggv.json"
    GGV.save(file)
    assert GGVDiagram.load(file) == GGV
    data = json.loads(file.read_text())
    del data["radii"]
    file.write_text(json.dumps(data))
    with pytest.raises(GGVError, match="radii"):
        GGVDiagram.load(file)
    data = GGV.to_dict()
    data["radii"] = data["radii"][:-1]
    with pytest.raises(GGVError, match=r"radii must be \(speeds, directions\)"):
        GGVDiagram.from_dict(data)


@given(speed=st.floats(5.0, 45.0), direction=st.floats(-np.pi, np.pi))
def test_ggv_radius_along_a_ray_lies_on_the_boundary_edge(speed, direction):
    """GGVDiagram.radius_along: the ray's point lies on the edge between the two boundary
    vertices about it (their cross product with it vanishes), and at the grid's own
    directions it is the radius itself."""
    ggv = shipped_ggv()
    vertices = ggv.boundary(speed)
    grid = np.asarray(ggv.directions)
    radius = ggv.radius_along(speed, np.array([direction]))[0]
    point = radius * np.array([np.cos(direction), np.sin(direction)])
    start = (np.searchsorted(grid, direction, side="right") - 1) % len(grid)
    a, b = vertices[start], vertices[(start + 1) % len(grid)]
    edge, offset = b - a, point - a
    assert edge[0] * offset[1] - edge[1] * offset[0] == pytest.approx(0.0, abs=1e-9)
    assert ggv.radius_along(speed, grid) == pytest.approx(ggv.radii_at(speed), abs=1e-12)
