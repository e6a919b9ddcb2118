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
