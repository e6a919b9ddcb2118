"""Obstacle parabolas opened to the swerve (nearlimit.swerve) against closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from nearlimit.obstacles import bounding_parabola
from nearlimit.swerve import swerve_distance, swerve_parabola

SHARE, BETA = 0.5, 8.18  # the swerve's share of beta and the identified envelope's beta, m/s^2


def bang_bang_distance(displacement: float, speed: float, accel: float, dt: float = 1e-4):
    """Road covered by a lateral move of ``displacement`` m at ``speed`` m/s: full lateral
    acceleration until halfway, full deceleration after, integrated numerically."""
    y, vy, x = 0.0, 0.0, 0.0
    while y < displacement / 2:
        vy += accel * dt
        y += vy * dt
        x += speed * dt
    while vy > 0:
        vy -= accel * dt
        y += max(vy, 0.0) * dt
        x += speed * dt
    return x, y


@given(
    displacement=st.floats(0.5, 4.0),
    speed=st.floats(3.0, 35.0),
    accel=st.floats(2.0, 8.0),
)
def test_swerve_distance_is_the_road_a_bang_bang_lateral_move_takes(displacement, speed, accel):
    x, y = bang_bang_distance(displacement, speed, accel)
    assert y == pytest.approx(displacement, rel=2e-3)
    assert float(swerve_distance(displacement, speed, accel)) == pytest.approx(x, rel=2e-3)


@pytest.mark.parametrize("speed", [8.0, 15.0, 25.0, 35.0])
def test_the_opened_parabola_drops_by_the_swerve_within_its_distance(speed):
    """Its boundary falls by the whole vertex offset within eq. (1)'s distance of the vertex,
    and it still holds the paper's parabola (wider, never narrower)."""
    paper = bounding_parabola((0.0, 0.0), 1.0, 0.0, side=1)
    opened = swerve_parabola(paper, speed, SHARE, BETA)
    d = opened.vertex_offset
    length = float(swerve_distance(d, speed, SHARE * BETA))
    drop = opened.width_coefficient * length**2
    assert drop == pytest.approx(d, rel=1e-9) or opened.width_coefficient == paper.width_coefficient
    assert opened.width_coefficient <= paper.width_coefficient
    xi = np.linspace(-30.0, 30.0, 61)
    assert np.all(opened.boundary(xi)[:, 1] >= paper.boundary(xi)[:, 1] - 1e-12)


@given(speed=st.floats(0.0, 40.0), radius=st.floats(0.4, 1.2))
def test_the_parabola_never_narrows_below_the_floor_speed(speed, radius):
    """Closed form: c = min(c_paper, a / (4 max(v, v_floor)^2)) with a = share beta, so a car
    braking below 5 m/s sees the parabola it saw at 5 m/s (pitfall 35), and a faster car sees
    eq. (1)'s opening for its own speed."""
    paper = bounding_parabola((0.0, 0.0), radius, 0.0, side=1)
    opened = swerve_parabola(paper, speed, SHARE, BETA)
    expected = min(paper.width_coefficient, SHARE * BETA / (4.0 * max(speed, 5.0) ** 2))
    assert opened.width_coefficient == pytest.approx(expected, rel=1e-12)
    at_floor = swerve_parabola(paper, 5.0, SHARE, BETA)
    if speed <= 5.0:
        assert opened.width_coefficient == at_floor.width_coefficient


@given(
    speed=st.floats(0.0, 35.0),
    obstacle_speed=st.floats(-15.0, 15.0),
    heading=st.floats(-np.pi, np.pi),
)
def test_the_closing_speed_is_the_cars_less_the_obstacles_along_the_path(
    speed, obstacle_speed, heading
):
    """A straight at ``heading``; obstacles moving along it at ``obstacle_speed`` (negative:
    oncoming), by a ground velocity along it, by a ground velocity across it, and standing."""
    from nearlimit.obstacles import CircleObstacle, PathMotion, place_obstacle
    from nearlimit.path import ReferencePath, Straight
    from nearlimit.swerve import closing_speed

    path = ReferencePath.from_segments([Straight(400.0)], start_heading=heading)
    x, y = path.offset_point(150.0, 0.4)
    t = np.array([np.cos(heading), np.sin(heading)])
    n = np.array([-t[1], t[0]])
    along_path = CircleObstacle(x, y, 0.8, along=PathMotion(path, 150.0, 0.4, abs(obstacle_speed)))
    along = CircleObstacle(x, y, 0.8, *(obstacle_speed * t))
    across = CircleObstacle(x, y, 0.8, *(obstacle_speed * n))
    standing = CircleObstacle(x, y, 0.8)
    time = 2.0
    closing = {
        "along path": (along_path, speed - abs(obstacle_speed)),
        "along": (along, speed - obstacle_speed),
        "across": (across, speed),
        "standing": (standing, speed),
    }
    for name, (obstacle, expected) in closing.items():
        placed = place_obstacle(obstacle, path, time=time)
        assert closing_speed(placed, speed, time) == pytest.approx(expected, abs=1e-6), name


def _straight_request(obstacle, car_lateral: float, speed: float = 15.0):
    """A request on a 300 m straight, the car ``car_lateral`` m left of the path at s = 20 m."""
    from nearlimit.envelope import paper_envelope
    from nearlimit.horizon import prepare_request
    from nearlimit.obstacles import place_obstacle
    from nearlimit.path import ReferencePath, Straight

    path = ReferencePath.from_segments([Straight(300.0)])
    state = np.array([20.0, car_lateral, 0.0, speed, 0.0, 0.0])
    placed = place_obstacle(obstacle, path)
    return prepare_request(state, path, paper_envelope(), 1.0, (placed,)), path


@given(
    obstacle_lateral=st.floats(-1.0, 1.0),
    car_lateral=st.floats(-3.5, 3.5),
    radius=st.floats(0.4, 1.2),
)
def test_the_swerve_move_is_the_vertex_offset_less_where_the_car_is_in_the_obstacle_frame(
    obstacle_lateral, car_lateral, radius
):
    """On a straight the move is eta_v - side eta_car, with eta_car the car's lateral
    coordinate in the parabola's own frame (Parabola.local), not the path's."""
    from nearlimit.obstacles import CircleObstacle

    request, _ = _straight_request(CircleObstacle(60.0, obstacle_lateral, radius), car_lateral)
    (parabola,) = request.obstacles
    _, eta_car = parabola.local(request.state[:2])
    expected = parabola.vertex_offset - parabola.side * float(eta_car)
    assert request.swerve_moves == pytest.approx((expected,), abs=1e-6)


def test_a_moving_obstacles_move_is_the_largest_over_its_positions():
    """An obstacle 60 m ahead crossing to the left at 0.5 m/s, passed on the left: over the
    3 s horizon it reaches 1.5 m further left, so the move is eta_v - (car - 1.5) (closed
    form), 1.5 m more than it is now."""
    from nearlimit.obstacles import CircleObstacle

    obstacle = CircleObstacle(60.0, 0.0, 0.8, vy=0.5)
    request, _ = _straight_request(obstacle, 0.5)
    (parabola,) = request.obstacles
    assert parabola.side == 1
    horizon = request.horizon
    expected = parabola.vertex_offset - (0.5 - 0.5 * horizon)
    assert request.swerve_moves[0] == pytest.approx(expected, abs=1e-6)


def test_an_obstacle_the_car_is_beside_already_has_no_swerve_zone():
    """The car on the path gets the obstacle's zone from eq. (1)'s lead for the whole vertex
    offset; the car beyond the vertex on the passing side gets none; the paper's request
    (no moves) sizes the zone for a car on the path wherever the car is."""
    from dataclasses import replace

    from nearlimit.obstacles import CircleObstacle
    from nearlimit.swerve import SWERVE_SHARE, swerve_zones

    obstacle = CircleObstacle(80.0, -0.3, 1.0)
    on_path, _ = _straight_request(obstacle, 0.0)
    (parabola,) = on_path.obstacles
    beside, _ = _straight_request(obstacle, parabola.side * (parabola.vertex_offset + 0.2) - 0.3)
    zones = swerve_zones(on_path)
    lead = swerve_distance(
        on_path.swerve_moves[0], on_path.v_max, SWERVE_SHARE * on_path.envelope.beta
    )
    start = on_path.obstacle_sigma[0] - parabola.half_length - lead
    sigma = on_path.speed_limit_sigma
    expected = (sigma >= start) & (sigma <= on_path.obstacle_sigma[0] + parabola.half_length)
    assert np.any(expected) and np.array_equal(zones, expected)
    assert beside.swerve_moves[0] < 0.0 and not np.any(swerve_zones(beside))
    assert np.any(swerve_zones(replace(beside, swerve_moves=())))


def test_a_mover_in_its_lane_asks_the_move_from_its_lane_offset():
    """An obstacle driving along the path 0.6 m right of it at 8 m/s: its offset is the
    lane's over the whole horizon, so the move is eta_v - side (car - (-0.6))."""
    from nearlimit.envelope import paper_envelope
    from nearlimit.horizon import prepare_request
    from nearlimit.obstacles import CircleObstacle, PathMotion, place_obstacle
    from nearlimit.path import ReferencePath, Straight

    path = ReferencePath.from_segments([Straight(300.0)])
    obstacle = CircleObstacle(60.0, -0.6, 0.8, along=PathMotion(path, 60.0, -0.6, 8.0))
    state = np.array([20.0, 1.2, 0.0, 15.0, 0.0, 0.0])
    request = prepare_request(state, path, paper_envelope(), 1.0, (place_obstacle(obstacle, path),))
    (parabola,) = request.obstacles
    expected = parabola.vertex_offset - parabola.side * (1.2 + 0.6)
    assert request.swerve_moves == pytest.approx((expected,), abs=1e-9)


def test_moves_that_do_not_match_the_obstacles_are_refused_by_name():
    from dataclasses import replace

    from nearlimit.obstacles import CircleObstacle

    request, _ = _straight_request(CircleObstacle(60.0, 0.3, 0.8), 0.0)
    with pytest.raises(ValueError, match="2 swerve moves for 1 obstacles"):
        replace(request, swerve_moves=(1.0, 2.0))


def test_the_guards_other_side_and_the_escapes_clear_road_drop_the_moves():
    """The moves were for the sides before the flip: the guard's other-side request sizes
    its zones for a car on the path. The car beside the obstacle has no zone before the flip
    and the full zone after it."""
    from nearlimit.escape import without_obstacles
    from nearlimit.guard import other_side
    from nearlimit.obstacles import CircleObstacle
    from nearlimit.swerve import swerve_zones

    obstacle = CircleObstacle(80.0, -0.3, 1.0)
    on_path, _ = _straight_request(obstacle, 0.0)
    (parabola,) = on_path.obstacles
    beside, _ = _straight_request(obstacle, parabola.side * (parabola.vertex_offset + 0.2) - 0.3)
    flipped = other_side(beside)
    assert flipped.swerve_moves == () and flipped.obstacles[0].side == -parabola.side
    assert not swerve_zones(beside).any() and swerve_zones(flipped).any()
    assert without_obstacles(beside).swerve_moves == ()
