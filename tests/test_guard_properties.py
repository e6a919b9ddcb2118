"""Property tests of the guarded planners (issue "Safe plans", item 6): random requests with
static and moving obstacles at 5-35 m/s, for nlp, scp and kinematic behind the safety guard.

Every plan a guarded planner returns passes the plan check with the guard's margin, or is
its emergency plan; every checked double-integrator plan keeps its controls inside the
envelope; and an emergency plan that follows a plan which passed passes the check itself.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from closed_loop.car import car_geometry
from nearlimit.envelope import identified_envelope
from nearlimit.fallback import braking_plan
from nearlimit.guard import CHECK_MARGIN, SafetyGuard, braking_targets, other_side
from nearlimit.horizon import prepare_request
from nearlimit.obstacles import CircleObstacle, PathMotion, place_obstacle
from nearlimit.path import Arc, ReferencePath, Straight
from nearlimit.plan_check import check_plan
from planner_convex import ScpPlanner
from planner_nlp import NlpPlanner
from sim.vehicle import VehicleParams

ENV = identified_envelope()
CAR = car_geometry(VehicleParams())
HALF_WIDTH = 5.0


@pytest.fixture(scope="module")
def planners():
    return {  # the planners by name as the command line builds them (nlp, scp: the point mass)
        "nlp": NlpPlanner(model="point-mass", gamma=ENV.gamma),
        "kinematic": NlpPlanner(model="kinematic-bicycle", gamma=ENV.gamma),
        "scp": ScpPlanner(gamma=ENV.gamma, model="point-mass"),
        "nlp-eq7": NlpPlanner(gamma=ENV.gamma),
    }


@st.composite
def scenes(draw):
    """A path (a straight, or a straight into an arc), the car's speed, and 1-3 obstacles
    ahead within 1 m of the path, the first of them possibly moving."""
    radius = draw(st.floats(30.0, 150.0))
    turn = draw(st.sampled_from([0.0, 1.0, -1.0]))
    segments = [Straight(40.0)] + ([Arc(radius, turn * 1.5)] if turn else [Straight(150.0)])
    path = ReferencePath.from_segments(segments)
    speed = draw(st.floats(5.0, 35.0))
    count = draw(st.integers(1, 3))
    obstacles = []
    for i in range(count):
        s = draw(st.floats(15.0, 90.0)) + 30.0 * i
        offset = draw(st.floats(-1.0, 1.0))
        radius_o = draw(st.floats(0.4, 1.2))
        x, y = path.offset_point(min(s, path.length), offset)
        along = None
        if i == 0 and draw(st.booleans()):
            along = PathMotion(path, min(s, path.length), offset, draw(st.floats(0.0, 10.0)))
        obstacles.append(CircleObstacle(float(x), float(y), radius_o, along=along))
    return path, speed, tuple(obstacles)


def _request(path, speed, obstacles, time=0.0, state=None):
    if state is None:
        xy, heading = path.position(0.0), float(path.heading_at(0.0))
        state = np.array([xy[0], xy[1], heading, speed, 0.0, 0.0])
    placed = tuple(place_obstacle(o, path, time=time) for o in obstacles)
    return prepare_request(
        state, path, ENV, 1.0, placed, time=time, s_hint=0.0, road_half_width=HALF_WIDTH
    )


@pytest.mark.parametrize("name", ["nlp", "scp", "kinematic", "nlp-eq7"])
@settings(max_examples=20)
@given(scene=scenes())
def test_guarded_plans_pass_the_check_or_are_emergency_plans(planners, name, scene):
    path, speed, obstacles = scene
    inner = planners[name]
    inner.reset()
    guard = SafetyGuard(inner, path, HALF_WIDTH, CAR)
    request = _request(path, speed, obstacles)
    first = guard.plan(request)
    verdict = check_plan(first, path, HALF_WIDTH, obstacles, CAR, CHECK_MARGIN)
    assert verdict.safe or first.emergency, verdict.reason
    if not first.emergency and first.model in ("double-integrator", "point-mass"):
        assert np.all(request.envelope.margins(first.controls, request.v0) >= -1e-2)
    # The next replanning, 0.1 s on, from where the plan said the car would be.
    xy, heading, v, _ = first.sample(0.1)
    state = np.array([xy[0], xy[1], heading, max(v, 0.0), 0.0, 0.0])
    second = guard.plan(_request(path, speed, obstacles, time=0.1, state=state))
    if second.emergency and verdict.safe:
        again = check_plan(second, path, HALF_WIDTH, obstacles, CAR, 0.0)
        assert again.safe, again.reason


def test_an_emergency_plan_follows_the_last_safe_plan():
    """A script whose second plan drives into an obstacle: the guard's emergency plan brakes
    along the first plan's path and passes."""
    path = ReferencePath.from_segments([Straight(200.0)])
    obstacle = CircleObstacle(45.0, 0.0, 1.0)
    request = _request(path, 10.0, (obstacle,))
    guard = SafetyGuard(_Reckless(), path, HALF_WIDTH, CAR)
    first = guard.plan(request)
    assert not first.emergency
    second = guard.plan(replace(_request(path, 10.0, (obstacle,), time=0.1)))
    assert second.emergency
    assert check_plan(second, path, HALF_WIDTH, (obstacle,), CAR, 0.0).safe


class _Script:
    """A scripted planner's warm state: how many plans it made."""

    def __init__(self):
        self.made = 0

    def reset(self):
        """Nothing to forget."""

    def snapshot(self):
        return self.made

    def restore(self, snapshot):
        self.made = snapshot


def _through_at_20(request):
    """A plan along the reference at 20 m/s from the request's position, barely braking."""
    fast = replace(request, state=np.array([*request.state[:3], 20.0, 0.0, 0.0]))
    return replace(braking_plan(fast, 0.01, "path"), success=True, fallback=False)


class _Reckless(_Script):
    """Plans a stop short of x = 30 m first, then straight through x = 45 m at 20 m/s."""

    name = "reckless"

    def plan(self, request):
        self.made += 1
        if self.made == 1:
            return replace(braking_plan(request, 2.0, "path"), success=True, fallback=False)
        return _through_at_20(request)


@pytest.mark.parametrize("name", ["nlp", "scp", "kinematic"])
def test_the_braking_guess_brakes(planners, name):
    """The guard's fourth start asks every stage for a stop: from 20 m/s on a clear straight
    with an obstacle 80 m ahead, its plan slows at every stage and ends below 3 m/s (20 m/s
    less 3 s of braking at 0.65 |a_min| or more), where the same request unchanged plans to
    go on at speed. (Lowering v_max alone, as the guard once did, changed neither.)"""
    path = ReferencePath.from_segments([Straight(400.0)])
    request = _request(path, 20.0, (CircleObstacle(100.0, 3.5, 0.5),))
    planner = planners[name]
    planner.reset()
    cruising = planner.plan(request)
    planner.reset()
    braking = planner.plan(braking_targets(request))
    assert cruising.speed[-1] > 15.0
    assert np.all(np.diff(braking.speed) <= 1e-3)  # the solvers stop to within 1e-4 m/s
    assert braking.speed[-1] < 20.0 - 3.0 * 0.65 * abs(request.a_min)


def test_a_braking_guess_that_passes_is_taken_before_the_other_side():
    """Both the braking guess and the other side pass where the request's own plans do not:
    the guard returns the braking plan, though the other side's cost is lower (the next
    request is posed on the first side again, where the braking plan leaves the car room)."""
    path = ReferencePath.from_segments([Straight(200.0)])
    obstacle = CircleObstacle(45.0, 0.0, 1.0)
    guard = SafetyGuard(_SideTaker(), path, HALF_WIDTH, CAR)
    plan = guard.plan(_request(path, 10.0, (obstacle,)))
    assert not plan.emergency
    assert plan.message == "braking"
    assert [reason.split(":")[0] for _, reason in plan.rejected][1:] == [
        "cold start",
        "obstacle-free guess",
    ]
    assert plan.rejected[0][1].startswith("obstacle 1")


class _SideTaker(_Script):
    """Plans through the obstacle at 20 m/s, except on the other side (a stop short of it
    at 2 m/s^2, cost 1) and for the braking guess (the same stop, cost 1000)."""

    name = "side-taker"

    def plan(self, request):
        flipped = bool(request.obstacles) and request.obstacles[0].side != 1
        if request.speed_target_cap == 0.0 or flipped:
            braking = request.speed_target_cap == 0.0
            stop = braking_plan(request, 2.0, "path")
            return replace(
                stop,
                success=True,
                fallback=False,
                cost=1000.0 if braking else 1.0,
                message="braking" if braking else "other side",
            )
        return replace(_through_at_20(request), cost=5.0)


def test_the_guard_checks_the_obstacles_left_behind(planners):
    """An obstacle the planners no longer see (``passed_circles``) still fails a plan that
    reaches it: put on the plan's own path 1 s ahead, the check names it."""
    path = ReferencePath.from_segments([Straight(200.0)])
    request = _request(path, 15.0, ())
    guard = SafetyGuard(planners["nlp"], path, HALF_WIDTH, CAR)
    plan = planners["nlp"].plan(request)
    assert guard.check(plan, request).safe
    xy, _, _, _ = plan.sample(1.0)
    blocked = replace(request, passed_circles=(CircleObstacle(float(xy[0]), float(xy[1]), 0.5),))
    verdict = guard.check(plan, blocked)
    assert not verdict.safe and "obstacle 1" in verdict.reason


def test_the_other_side_flips_the_obstacles_that_overlap_the_nearest():
    """Two obstacles left of the path 2 m apart (their shapes overlap along it) are both
    passed on the right; the other side passes both on the left, and a third 23 m on keeps
    its side."""
    path = ReferencePath.from_segments([Straight(200.0)])
    obstacles = (
        CircleObstacle(30.0, 0.5, 0.6),
        CircleObstacle(32.0, 0.4, 0.6),
        CircleObstacle(55.0, 0.3, 0.6),
    )
    request = _request(path, 10.0, obstacles)
    assert [p.side for p in request.obstacles] == [-1, -1, -1]
    flipped = other_side(request)
    assert [p.side for p in flipped.obstacles] == [1, 1, -1]
    assert [p.centre for p in flipped.obstacles] == [p.centre for p in request.obstacles]


def test_the_other_side_of_a_request_without_arc_lengths_flips_the_nearest_alone():
    path = ReferencePath.from_segments([Straight(200.0)])
    obstacles = (CircleObstacle(30.0, 0.5, 0.6), CircleObstacle(32.0, 0.4, 0.6))
    request = replace(_request(path, 10.0, obstacles), obstacle_sigma=())
    assert [p.side for p in other_side(request).obstacles] == [1, -1]
