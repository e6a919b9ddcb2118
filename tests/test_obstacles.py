"""Bounding parabolas (paper Fig. 5) contain their obstacle and guarantee clearance."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from nearlimit.obstacles import (
    CircleObstacle,
    ParabolaMargins,
    bounding_parabola,
    footprint_clearance,
    grown_half_sizes,
    left_behind,
    passing_side,
    place_obstacle,
)
from nearlimit.path import Arc, ReferencePath, Straight

MARGINS = ParabolaMargins()
cases = st.tuples(
    st.floats(-100, 100),
    st.floats(-100, 100),
    st.floats(0.2, 3.0),
    st.floats(-np.pi, np.pi),
    st.sampled_from([1, -1]),
)


@given(case=cases, phi=st.floats(0, 2 * np.pi), share=st.floats(0.0, 1.0))
def test_parabola_contains_circle_inflated_by_half_width_and_safety(case, phi, share):
    x, y, radius, heading, side = case
    parabola = bounding_parabola((x, y), radius, heading, side, MARGINS)
    rho = share * (radius + MARGINS.half_width + MARGINS.safety)
    point = np.array([x + rho * np.cos(phi), y + rho * np.sin(phi)])
    assert parabola(*point) > 0


@given(
    case=cases, xi=st.floats(-40, 40), heading_error=st.floats(-0.15, 0.15), beyond=st.floats(0, 3)
)
def test_com_outside_parabola_means_footprint_clear_of_circle(case, xi, heading_error, beyond):
    x, y, radius, heading, side = case
    parabola = bounding_parabola((x, y), radius, heading, side, MARGINS)
    # A CoM on or outside the boundary, car turned within the tolerance of the path tangent.
    edge = parabola.boundary(np.array([xi]))[0]
    normal = side * np.array([-np.sin(heading), np.cos(heading)])
    com = edge + beyond * normal
    assert parabola(*com) <= 1e-9
    gap = footprint_clearance(
        com, heading + heading_error, MARGINS.half_length, MARGINS.half_width, (x, y), radius
    )
    assert gap >= MARGINS.safety - 1e-9


@given(case=cases, xi=st.floats(-200, 200), extra=st.floats(0, 20))
def test_passing_side_beyond_the_vertex_is_free(case, xi, extra):
    x, y, radius, heading, side = case
    parabola = bounding_parabola((x, y), radius, heading, side, MARGINS)
    t = np.array([np.cos(heading), np.sin(heading)])
    n = np.array([-t[1], t[0]])
    point = np.array([x, y]) + xi * t + side * (parabola.vertex_offset + extra) * n
    assert parabola(*point) <= 1e-9


def test_parabola_value_matches_its_local_form():
    parabola = bounding_parabola((3.0, -2.0), 1.0, 0.7, -1, MARGINS)
    points = np.random.default_rng(0).uniform(-10, 10, size=(50, 2))
    xi, eta = parabola.local(points)
    local = parabola.vertex_offset - parabola.side * eta - parabola.width_coefficient * xi**2
    assert np.allclose(parabola(points[:, 0], points[:, 1]), local)


def test_parabola_width_follows_margins():
    half_x, half_y = grown_half_sizes(1.0, MARGINS)
    parabola = bounding_parabola((0.0, 0.0), 1.0, 0.0, 1, MARGINS)
    assert parabola.vertex_offset == pytest.approx(half_y + MARGINS.vertex_clearance)
    # The boundary passes through the grown box's top corners.
    assert parabola(half_x, half_y) == pytest.approx(0.0, abs=1e-12)


def test_passing_side_rule():
    assert passing_side(0.5, 0.0) == -1  # obstacle left of the path: pass right
    assert passing_side(-0.5, 0.1) == 1
    assert passing_side(0.0, 0.05) == 1  # on the path in a left turn: pass inside (left)
    assert passing_side(0.0, -0.05) == -1
    assert passing_side(0.0, 0.0) == 1


def test_placed_obstacle_on_a_curve_uses_the_tangent():
    path = ReferencePath.from_segments([Straight(20.0), Arc(20.0, np.pi)])
    s = 20.0 + 20.0 * np.pi / 2  # quarter circle: the tangent points along +Y
    centre = path.offset_point(s, 0.5)
    placed = place_obstacle(CircleObstacle(*centre, 1.0), path, MARGINS)
    assert placed.s == pytest.approx(s, abs=1e-3)
    assert placed.lateral_offset == pytest.approx(0.5, abs=1e-3)
    assert placed.parabola.side == -1
    assert np.cos(placed.parabola.axis_heading) == pytest.approx(0.0, abs=1e-3)


def test_footprint_clearance_by_hand():
    # Car at the origin heading +X, 2 x 1 half-sizes; circle of radius 1 at (5, 0): gap 2.
    assert footprint_clearance([0, 0], 0.0, 2.0, 1.0, (5.0, 0.0), 1.0) == pytest.approx(2.0)
    # Circle beside the car's corner.
    assert footprint_clearance([0, 0], 0.0, 2.0, 1.0, (5.0, 5.0), 1.0) == pytest.approx(5.0 - 1.0)
    # Turned by 90 deg the car's half-length points along Y.
    assert footprint_clearance([0, 0], np.pi / 2, 2.0, 1.0, (0.0, 4.0), 1.0) == pytest.approx(1.0)
    # Overlap is negative.
    assert footprint_clearance([0, 0], 0.0, 2.0, 1.0, (2.5, 0.0), 1.0) == pytest.approx(-0.5)


@given(
    x=st.floats(-50, 50),
    y=st.floats(-50, 50),
    heading=st.floats(-np.pi, np.pi),
    bearing=st.floats(np.pi / 2 + 0.01, 3 * np.pi / 2 - 0.01),
    distance=st.floats(0.5, 30.0),
    radius=st.floats(0.2, 3.0),
    vx=st.floats(-15, 15),
    vy=st.floats(-15, 15),
    turn=st.floats(-np.pi, np.pi),
    travelled=st.floats(0.0, 60.0),
)
def test_an_obstacle_left_behind_stays_clear_of_a_car_driving_forward(
    x, y, heading, bearing, distance, radius, vx, vy, turn, travelled
):
    # Whatever left_behind says of an obstacle behind the car, a True must mean that the exact
    # footprint, standing or driven straight ahead at any speed, at any heading the car may turn
    # to where it stands, keeps the safety distance from it at every time of the horizon.
    position = np.array([x, y])
    centre = position + distance * np.array([np.cos(heading + bearing), np.sin(heading + bearing)])
    obstacle = CircleObstacle(float(centre[0]), float(centre[1]), radius, vx, vy)
    times = np.linspace(0.0, 3.0, 16)
    if not left_behind(obstacle, position, heading, times, MARGINS):
        return
    forward = np.array([np.cos(heading), np.sin(heading)])
    for t, fraction in zip(times, np.linspace(0.0, 1.0, len(times)), strict=True):
        for xy, psi in (
            (position, heading + turn),
            (position + fraction * travelled * forward, heading),
        ):
            clearance = footprint_clearance(
                xy, psi, MARGINS.half_length, MARGINS.half_width, obstacle.centre_at(t), radius
            )
            assert clearance > MARGINS.safety - 1e-9


def test_left_behind_by_hand():
    times = np.linspace(0.0, 3.0, 16)
    car, heading = np.array([0.0, 0.0]), 0.0
    reach = np.hypot(MARGINS.half_length, MARGINS.half_width) + MARGINS.safety
    assert left_behind(CircleObstacle(-(reach + 1.0) - 0.01, 0.0, 1.0), car, heading, times)
    assert not left_behind(CircleObstacle(-(reach + 1.0) + 0.01, 0.0, 1.0), car, heading, times)
    assert not left_behind(CircleObstacle(10.0, 0.0, 1.0), car, heading, times)  # ahead
    # 12 m behind, closing at 2.5 m/s: 4.5 m behind at the horizon's end, out of reach (3.69 m)
    assert left_behind(CircleObstacle(-12.0, 0.0, 1.0, vx=2.5), car, heading, times)
    # closing at 3 m/s it ends 3 m behind, within reach
    assert not left_behind(CircleObstacle(-12.0, 0.0, 1.0, vx=3.0), car, heading, times)
    # a car heading -x: the same obstacle at -12 m is ahead of it
    assert not left_behind(CircleObstacle(-12.0, 0.0, 1.0), car, np.pi, times)
