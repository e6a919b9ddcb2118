"""The offline obstacle-aware minimum-time trajectory (limit.offline, limit.footprint):
checked by the plan check (an independent sampling of the footprint), against the clear
path's limit lap (the QSS passes) and the footprint's exact distance to a circle."""

from __future__ import annotations

import json

import numpy as np
import pytest

from experiments.cli import main
from limit.footprint import circle_separation, road_corner_offsets
from limit.ggv import shipped_ggv
from limit.lap import limit_lap
from limit.offline import OfflineProblem, OfflineTrajectory, offline_lap
from nearlimit.car import CarGeometry
from nearlimit.data_files import CACHE_ENV
from nearlimit.obstacles import CircleObstacle, PathMotion, footprint_clearance
from nearlimit.path import ReferencePath, Straight
from nearlimit.plan_check import check_plan, footprint_offsets

GGV = shipped_ggv()
CAR = CarGeometry()
STRAIGHT = ReferencePath.from_segments([Straight(150.0)])
HALF_WIDTH = 5.0  # m
START_SPEED = 10.0  # m/s
DENSE = 0.005  # s, the plan check's sample spacing here (10 x finer than the guard's)


@pytest.fixture(autouse=True)
def _own_cache(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))


def _lap(obstacles, half_width=HALF_WIDTH, path=STRAIGHT, cache=False):
    problem = OfflineProblem(path, 1.0, START_SPEED, half_width, obstacles, CAR, GGV)
    return offline_lap(problem, cache=cache)


def _checked(trajectory: OfflineTrajectory, obstacles, half_width=HALF_WIDTH, path=STRAIGHT):
    return check_plan(trajectory.as_plan(), path, half_width, obstacles, CAR, spacing=DENSE)


@pytest.fixture(scope="module")
def clear_straight():
    """The straight without obstacles: (offline lap, the QSS limit lap)."""
    return (
        offline_lap(
            OfflineProblem(STRAIGHT, 1.0, START_SPEED, HALF_WIDTH, (), CAR, GGV), cache=False
        ),
        limit_lap(STRAIGHT, 1.0, START_SPEED, GGV, cache=False),
    )


def test_without_obstacles_on_a_straight_it_is_the_qss_limit_lap(clear_straight):
    """Full acceleration along a straight from 10 m/s: the QSS passes' time within 0.5 %,
    the footprint on the road, ending at the speed the QSS reaches."""
    offline, qss = clear_straight
    assert offline.lap_time == pytest.approx(qss.lap_time, rel=0.005)
    assert offline.trajectory.speed[-1] == pytest.approx(qss.profile.speed[-1], rel=0.005)
    assert offline.max_footprint_offset_m <= HALF_WIDTH


@pytest.mark.parametrize(("offset", "radius"), [(0.0, 2.0), (0.3, 1.0), (3.6, 1.0)])
def test_one_obstacle_on_a_straight_is_cleared_on_the_road(clear_straight, offset, radius):
    """The footprint clears the circle at every 5 ms sample and stays on the road; the time
    is no less than without it, and within 0.5 % of it when the obstacle is off the line."""
    obstacle = (CircleObstacle(80.0, offset, radius),)
    lap = _lap(obstacle)
    check = _checked(lap.trajectory, obstacle)
    assert check.safe, check.reason
    assert check.min_obstacle_clearance_m >= 0 and check.max_footprint_offset_m <= HALF_WIDTH
    clear = clear_straight[0].lap_time
    assert lap.lap_time >= clear - 1e-6
    if abs(offset) > radius + CAR.half_width:  # off the car's line: nearly free
        assert lap.lap_time == pytest.approx(clear, rel=0.005)
        assert lap.trajectory.sides == (-1,)  # the right holds the larger gap
    else:
        assert abs(np.interp(80.0, lap.trajectory.s, lap.trajectory.lateral)) > (
            radius - abs(offset) + CAR.half_width
        )


def test_a_road_closed_but_for_a_gap_is_passed_through_the_gap():
    """Two circles leave a 2.8 m gate between offsets -2.6 and 0.2 m of a 4 m half width
    road: the trajectory passes through it (its centre within the gate less the car's half
    width), clear of both and on the road."""
    half_width = 4.0
    gate = (CircleObstacle(80.0, 2.2, 2.0), CircleObstacle(80.0, -3.6, 1.0))
    lap = _lap(gate, half_width)
    check = _checked(lap.trajectory, gate, half_width)
    assert check.safe, check.reason
    lateral = np.interp(80.0, lap.trajectory.s, lap.trajectory.lateral)
    assert -2.6 + CAR.half_width < lateral < 0.2 - CAR.half_width
    assert lap.trajectory.sides == (-1, 1)


def test_a_closed_road_has_no_trajectory_and_names_the_obstacle():
    lap = _lap((CircleObstacle(40.0, 0.0, 1.0), CircleObstacle(80.0, 0.5, 4.6)))
    assert lap.trajectory is None and lap.lap_time is None
    assert "obstacle 2" in lap.message


def test_a_slower_car_ahead_is_overtaken_clear_of_its_predicted_positions(clear_straight):
    """A circle moving along the path at 6 m/s, 30 m ahead on the line: the plan check
    against its motion (centre_at of every sampled time) passes, while the trajectory drives
    through where it stood at t = 0 (it was planned against the motion); it costs time."""
    slower = CircleObstacle(30.0, 0.0, 1.0, along=PathMotion(STRAIGHT, 30.0, 0.0, 6.0))
    lap = _lap((slower,))
    check = _checked(lap.trajectory, (slower,))
    assert check.safe, check.reason
    static_check = _checked(lap.trajectory, (CircleObstacle(30.0, 0.0, 1.0),))
    assert not static_check.safe and static_check.min_obstacle_clearance_m < 0
    assert lap.lap_time > clear_straight[0].lap_time


def test_the_result_is_cached_per_content(tmp_path):
    obstacle = (CircleObstacle(80.0, 0.3, 1.0),)
    first = _lap(obstacle, cache=True)
    again = _lap(obstacle, cache=True)
    assert again.lap_time == first.lap_time and again.solve_time_s == first.solve_time_s
    np.testing.assert_array_equal(again.trajectory.xy, first.trajectory.xy)
    _lap((CircleObstacle(80.0, 0.4, 1.0),), cache=True)
    assert len(list((tmp_path / "cache" / "offline_laps").glob("*.json"))) == 2


def test_the_separation_margin_at_its_best_direction_is_the_footprints_distance():
    """max over w of the smallest of the four margins, minus the radius, is the distance
    from the rectangle to the circle (nearlimit.obstacles.footprint_clearance) outside it
    (directions every 0.3 mrad: within 1 mm)."""
    rng = np.random.default_rng(3)
    angles = np.linspace(-np.pi, np.pi, 20001)
    wx, wy = np.cos(angles), np.sin(angles)
    for _ in range(20):
        p, heading = rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi)
        centre, radius = rng.uniform(-8, 8, 2), 0.7
        exact = footprint_clearance(p, heading, CAR.half_length, CAR.half_width, centre, radius)
        if exact + radius <= 0.01:
            continue  # the centre inside the rectangle: no separating direction
        margins = circle_separation(
            wx, wy, p[0], p[1], np.cos(heading), np.sin(heading), *centre, CAR
        )
        best = np.max(np.min(margins, axis=0)) - radius
        assert best <= exact + 1e-9  # no direction claims more room than there is
        assert best == pytest.approx(exact, abs=1e-3)  # the grid of directions finds it


def test_the_outer_corners_are_the_plan_checks_footprint_offset():
    rng = np.random.default_rng(4)
    lateral, relative = rng.uniform(-3, 3, 50), rng.uniform(-1.2, 1.2, 50)
    path_heading = rng.uniform(-np.pi, np.pi, 50)
    course = path_heading + relative
    left, right = road_corner_offsets(
        lateral,
        np.cos(path_heading),
        np.sin(path_heading),
        np.cos(course),
        np.sin(course),
        CAR,
    )
    farthest = np.maximum(np.max(left, axis=0), -np.min(right, axis=0))
    np.testing.assert_allclose(farthest, footprint_offsets(lateral, relative, CAR), atol=1e-12)


def test_the_limit_command_reports_both_times(tmp_path, capsys):
    scenario = tmp_path / "one.toml"
    scenario.write_text(
        'name = "one"\nstart_speed = 10.0\nhalf_width = 5.0\n'
        '[[segment]]\nkind = "straight"\nlength = 150.0\n'
        "[[obstacle]]\ns = 80.0\noffset = 0.3\nradius = 1.0\n"
    )
    out = tmp_path / "limit.json"
    assert main(["limit", str(scenario), "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    report = json.loads(out.read_text())
    expected = _lap((CircleObstacle(80.0, 0.3, 1.0),))
    assert report["offline"]["min_time_s"] == pytest.approx(expected.lap_time, rel=1e-9)
    assert report["limit_lap_time_s"] <= report["offline"]["min_time_s"]
    assert f"obstacle-aware minimum time {expected.lap_time:.2f} s" in printed
