"""Which parabola each planning stage sees (nearlimit.stage_obstacles), against closed forms."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nearlimit.envelope import identified_envelope
from nearlimit.horizon import HorizonConfig, prepare_request
from nearlimit.obstacles import CircleObstacle, place_obstacle
from nearlimit.path import Arc, ReferencePath, Straight
from nearlimit.stage_obstacles import stage_parabolas

ENV = identified_envelope()
LEAD_IN = 30.0  # m of straight before the arc


def _standing_request(path, s_car, obstacles, speed=0.0, config=None):
    xy = path.position(s_car)
    state = [xy[0], xy[1], float(path.heading_at(s_car)), speed, 0.0, 0.0]
    config = config or HorizonConfig()
    return prepare_request(state, path, ENV, 1.0, obstacles, s_hint=s_car, config=config)


@settings(max_examples=25, deadline=None)
@given(
    radius=st.floats(20.0, 80.0),
    left=st.booleans(),
    distance=st.floats(4.0, 14.0),
    offset=st.floats(-1.0, 1.0),
)
def test_a_stage_in_a_curve_sees_the_obstacle_as_on_a_straight(radius, left, distance, offset):
    """A car standing on an arc of radius R, ``distance`` L along it before an obstacle
    ``offset`` d from the path: each stage's parabola (axis midway, the chord's direction) puts
    the car where the chord frame does, closed form: xi = -c +- d sin(L / 2R) (c = 2R sin(L/2R)
    the chord, + for a left turn), eta = -d cos(L / 2R). (The car's own tangent, the old axis,
    put it L^2 / 2R = 0.1-4.9 m across from there, inside the parabola.)"""
    turn = 1.0 if left else -1.0
    path = ReferencePath.from_segments([Straight(LEAD_IN), Arc(radius, turn * 2.0)])
    s_obstacle = LEAD_IN + 20.0
    centre = path.extended_offset_point(np.array([s_obstacle]), offset)[0]
    placed = place_obstacle(CircleObstacle(float(centre[0]), float(centre[1]), 0.5), path)
    config = HorizonConfig(swerve_parabolas=False)
    request = _standing_request(path, s_obstacle - distance, (placed,), config=config)
    sigma = np.zeros(request.steps + 1)
    coefficients, mask = stage_parabolas(request, sigma, 1)
    parabola = placed.parabola
    half_angle = distance / (2.0 * radius)
    xi = -2.0 * radius * np.sin(half_angle) + turn * offset * np.sin(half_angle)
    eta = -offset * np.cos(half_angle)
    expected = parabola.vertex_offset - parabola.side * eta - parabola.width_coefficient * xi**2
    x, y = request.reference(0.0)
    c = coefficients[:, 0]
    seen = c[:, 0] + c[:, 1] * x + c[:, 2] * y + c[:, 3] * x * x + c[:, 4] * x * y + c[:, 5] * y**2
    assert np.all(mask[:, 0] == 1.0)
    assert seen == pytest.approx(np.full(request.steps, expected), abs=0.02)


def test_a_stage_past_the_obstacle_sees_the_parabola_before_its_opening():
    """At 20 m/s the obstacle's parabola is opened for the approach (nearlimit.swerve); a
    stage predicted past the obstacle sees it at the placed width, one before it opened."""
    path = ReferencePath.from_segments([Straight(200.0)])
    placed = place_obstacle(CircleObstacle(60.0, 0.4, 0.8), path)
    request = _standing_request(path, 40.0, (placed,), speed=20.0)
    opened = request.obstacles[0]
    assert opened.width_coefficient < 0.5 * placed.parabola.width_coefficient
    sigma = np.linspace(0.0, 40.0, request.steps + 1)  # passes the obstacle 20 m ahead
    coefficients, _ = stage_parabolas(request, sigma, 1)
    points = np.column_stack([np.linspace(30.0, 90.0, 7), np.full(7, -1.5)])
    for k in range(request.steps):
        c = coefficients[k, 0]
        x, y = points[:, 0], points[:, 1]
        seen = c[0] + c[1] * x + c[2] * y + c[3] * x * x + c[4] * x * y + c[5] * y * y
        shape = placed.parabola if sigma[k + 1] > 20.0 else opened
        assert seen == pytest.approx(shape(x, y), abs=1e-9)


def _seen_from(path, s_obstacle, s_car, speed=27.0):
    """The mask of a request at ``speed`` whose stages all stand at ``s_car`` (m), for an
    obstacle on the path at ``s_obstacle``, and the obstacle's reach (m)."""
    centre = path.position(s_obstacle)
    placed = place_obstacle(CircleObstacle(float(centre[0]), float(centre[1]), 0.8), path)
    request = _standing_request(path, s_car, (placed,), speed=speed)
    parabola = request.obstacles[0]
    reach = np.sqrt(parabola.vertex_offset / parabola.width_coefficient) + parabola.half_length
    _, mask = stage_parabolas(request, np.zeros(request.steps + 1), 1, window=15.0)
    return mask[:, 0], reach


def test_a_stage_before_a_bend_does_not_see_an_obstacle_beyond_it():
    """paper-obstacles at 27 m/s: an obstacle 15 m into an R = 20 m arc (0.75 rad of turn)
    and a stage 40 m before it on the straight, within the opened parabola's reach (about
    48 m): the parabola turned midway put the obstacle 10 m across the straight and pushed
    the plan 5 m off the road, so the stage sees it only within the fixed 15 m window. On a
    straight the same distance is seen (the whole reach)."""
    bend = ReferencePath.from_segments([Straight(100.0), Arc(20.0, np.pi / 2), Straight(60.0)])
    mask, reach = _seen_from(bend, 115.0, 75.0)
    assert reach > 40.0 and np.all(mask == 0.0)
    mask, _ = _seen_from(bend, 115.0, 101.0)  # 14 m before it: inside the fixed window
    assert np.all(mask == 1.0)
    mask, _ = _seen_from(bend, 108.0, 75.0)  # 8 m into the arc: 0.4 rad of turn
    assert np.all(mask == 1.0)
    straight = ReferencePath.from_segments([Straight(200.0)])
    mask, _ = _seen_from(straight, 115.0, 75.0)
    assert np.all(mask == 1.0)
