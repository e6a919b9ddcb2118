"""Emergency plans that steer as well as brake (nearlimit.emergency, nearlimit.guard)."""

from __future__ import annotations

import numpy as np
import pytest

from nearlimit.car import CarGeometry
from nearlimit.emergency import (
    half_cosine,
    start_offset,
    swerve_curvature,
    swerve_length,
    swerving_brakes,
)
from nearlimit.envelope import identified_envelope
from nearlimit.fallback import grip_braking, grip_braking_plan
from nearlimit.guard import SafetyGuard
from nearlimit.horizon import prepare_request
from nearlimit.obstacles import CircleObstacle, place_obstacle
from nearlimit.path import ReferencePath, Straight
from nearlimit.plan_check import check_plan
from tests.test_plan_check import _Scripted, straight_plan

CAR = CarGeometry()
ROAD = ReferencePath.from_segments([Straight(300.0)])
ENV = identified_envelope()


def test_the_half_cosine_peaks_at_the_lateral_acceleration_it_was_given():
    # Driven at 15 m/s, the offset change of 3 m over swerve_length peaks at 4 m/s^2.
    curvature = swerve_curvature(15.0, 4.0, CAR)
    assert curvature == pytest.approx(4.0 / 15.0**2)
    length = swerve_length(3.0, curvature)
    assert length == pytest.approx(np.pi * 15.0 * np.sqrt(3.0 / 8.0))
    sigma = np.linspace(0.0, 60.0, 60001)
    offset = half_cosine(sigma, -1.0, 2.0, length)
    lateral_accel = 15.0**2 * np.gradient(np.gradient(offset, sigma), sigma)
    assert np.max(np.abs(lateral_accel[sigma < length - 0.1])) == pytest.approx(4.0, rel=1e-3)
    assert offset[0] == -1.0 and offset[-1] == 2.0
    assert np.all(np.diff(offset) >= 0.0)  # no overshoot: the offset only moves toward 2 m


def _polygon_braking(lateral: float) -> float:
    """The braking (m/s^2) the envelope's polygon rows that bound u_x < 0 leave at |u_y| =
    ``lateral``: c a + |e| |u_y| <= b for a row (-c, e) with c > 0."""
    rows = [
        (-row[0], abs(row[1]), b)
        for row, b in zip(ENV.polygon_a, ENV.polygon_b, strict=True)
        if row[0] < 0
    ]
    return min((b - e * lateral) / c for c, e, b in rows)


def test_braking_gives_way_to_the_swerve_as_the_friction_ellipse_says():
    # On a straight: alpha sqrt(1 - share^2) while the swerve lasts (its first 20 m), or what
    # the polygon's braking rows leave at that lateral acceleration, then the hardest braking,
    # alpha, the braking rows or |a_min(v)|, whichever is smallest.
    state = np.array([0.0, 0.0, 0.0, 25.0, 0.0, 0.0])
    request = prepare_request(state, ROAD, ENV, 1.0, (), road_half_width=5.0)
    sigma, speed = grip_braking(request, lateral_share=0.6, share_distance=20.0)
    decel = -np.diff(speed) / request.step
    swerving = sigma[1:] < 20.0
    # (the straight's speed limit is finite: its cornering share is 8e-5 at 25 m/s, not 0)
    while_swerving = min(ENV.alpha * np.sqrt(1.0 - 0.6**2), _polygon_braking(0.6 * ENV.beta))
    assert decel[swerving] == pytest.approx(while_swerving, rel=1e-3)
    after = ~swerving & (speed[1:] > 0.0) & (sigma[:-1] >= 20.0)
    hardest = np.minimum(min(ENV.alpha, _polygon_braking(0.0)), np.abs(ENV.a_min(speed[1:][after])))
    assert decel[after] == pytest.approx(hardest, rel=0.02)  # a_min varies within the step


def _oncoming_request(time: float, speed: float):
    oncoming = CircleObstacle(55.0, 0.0, 1.0, vx=-12.0)
    placed = (place_obstacle(oncoming, ROAD, time=time),)
    state = np.array([speed * time, 0.0, 0.0, speed, 0.0, 0.0])
    request = prepare_request(
        state, ROAD, ENV, 1.0, placed, time=time, s_hint=speed * time, road_half_width=5.0
    )
    return request, oncoming


def test_every_swerve_stays_on_the_road_and_starts_where_the_car_is():
    request, _ = _oncoming_request(0.0, 20.0)
    plans = swerving_brakes(request, 5.0, CAR, margin=0.25)
    assert len(plans) == 14
    assert start_offset(request) == pytest.approx(0.0, abs=1e-6)
    for plan in plans:
        assert plan.emergency
        np.testing.assert_allclose(plan.xy[0], request.state[:2], atol=1e-6)
        assert check_plan(plan, ROAD, 5.0, (), CAR, margin=0.25).safe
    # At walking pace the steering limit, not the grip, bounds the swerve's curvature.
    assert swerve_curvature(1.0, 4.0, CAR) == pytest.approx(np.tan(0.6) / CAR.wheelbase)


def test_an_oncoming_obstacle_is_escaped_by_steering_where_braking_alone_hits_it():
    # An obstacle on the centreline comes at 12 m/s; the car at 20 m/s meets it within the
    # horizon however hard it brakes: straight braking fails the check, the emergency plan
    # steers out of its way and passes.
    request, oncoming = _oncoming_request(0.2, 20.0)
    braking_only = grip_braking_plan(request, "path", "test", "")
    assert not check_plan(braking_only, ROAD, 5.0, (oncoming,), CAR).safe
    into_it = straight_plan(0.0, speed=20.0, t0=0.2)
    guard = SafetyGuard(_Scripted([into_it] * 10), ROAD, 5.0, CAR)
    plan = guard.plan(request)
    assert plan.emergency
    assert check_plan(plan, ROAD, 5.0, (oncoming,), CAR, margin=guard.margin).safe
    assert np.max(np.abs(plan.xy[:, 1])) > 2.0  # it moved aside
    assert plan.speed[-1] < plan.speed[0] - 10.0  # and braked
