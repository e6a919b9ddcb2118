"""The passing side chosen by trying both and then kept (nearlimit.passing, pitfall 33)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from closed_loop.car import car_geometry
from nearlimit.envelope import identified_envelope
from nearlimit.fallback import braking_plan
from nearlimit.guard import CHECK_MARGIN, SafetyGuard
from nearlimit.horizon import prepare_request
from nearlimit.obstacles import CircleObstacle, bounding_parabola, place_obstacle
from nearlimit.passing import blocks_path, obstacle_key, with_side, with_sides
from nearlimit.path import ReferencePath, Straight
from sim.vehicle import VehicleParams

ENV = identified_envelope()
CAR = car_geometry(VehicleParams())
HALF_WIDTH = 5.0
STRAIGHT = ReferencePath.from_segments([Straight(200.0)])


def _request(obstacles, time=0.0, speed=10.0):
    state = np.array([0.0, 0.0, 0.0, speed, 0.0, 0.0])
    placed = tuple(place_obstacle(o, STRAIGHT, time=time) for o in obstacles)
    return prepare_request(
        state, STRAIGHT, ENV, 1.0, placed, time=time, s_hint=0.0, road_half_width=HALF_WIDTH
    )


@given(
    heading=st.floats(-np.pi, np.pi),
    side=st.sampled_from([1, -1]),
    xi=st.floats(-20.0, 20.0),
    eta=st.floats(-8.0, 8.0),
)
def test_the_other_side_is_the_mirror_image_across_the_axis(heading, side, xi, eta):
    """p_o = eta_v - side eta - a xi^2: the parabola on the other side takes at (xi, -eta)
    the value the first takes at (xi, eta), for any point, from the coefficients alone."""
    centre = np.array([3.0, -2.0])
    parabola = bounding_parabola(tuple(centre), 0.8, heading, side)
    request = replace(_request(()), obstacles=(parabola,))
    flipped = with_side(request, 0, -side).obstacles[0]
    along = np.array([np.cos(heading), np.sin(heading)])
    normal = np.array([-along[1], along[0]])
    point = centre + xi * along + eta * normal
    mirror = centre + xi * along - eta * normal
    assert flipped.side == -side
    scale = 1.0 + abs(parabola(*point))
    assert abs(flipped(*mirror) - parabola(*point)) < 1e-9 * scale


@given(offset=st.floats(-4.0, 4.0), radius=st.floats(0.3, 1.5))
def test_an_obstacle_blocks_the_path_when_the_car_on_it_would_come_within_the_margin(
    offset, radius
):
    """On a straight the car centred on the path reaches half_width across: it comes within
    the margin of a circle at lateral ``offset`` exactly when |offset| - radius is less than
    half_width + margin."""
    circle = CircleObstacle(50.0, offset, radius)
    gap = abs(offset) - radius - CAR.half_width - CHECK_MARGIN
    if abs(gap) < 1e-9:
        return
    blocked = blocks_path(circle, 0.0, 50.0, STRAIGHT, CAR, CHECK_MARGIN)
    assert blocked == (gap < 0.0)


def test_sides_are_applied_to_the_obstacles_that_have_one():
    near, far = CircleObstacle(30.0, 0.2, 0.5), CircleObstacle(60.0, -0.2, 0.5)
    request = _request((near, far))
    assert [p.side for p in request.obstacles] == [-1, 1]  # the static rule: away from it
    sided = with_sides(request, {obstacle_key(far): -1})
    assert [p.side for p in sided.obstacles] == [-1, -1]
    assert sided.obstacles[0] is request.obstacles[0]


class _SidePriced:
    """Drives on at its speed 2.5 m to the nearest obstacle's passing side of the path (a plan
    that passes the check on either side of an obstacle on the path), with a cost that depends
    on that side: ``prices[side]``. Counts its plans."""

    name = "side-priced"

    def __init__(self, prices):
        self.prices = dict(prices)
        self.made = 0

    def reset(self):
        """Nothing to forget."""

    def snapshot(self):
        return None

    def restore(self, snapshot):
        """Nothing to restore."""

    def plan(self, request):
        self.made += 1
        side = request.obstacles[0].side if request.obstacles else 0
        cruise = braking_plan(request, 0.01, "path")
        xy = cruise.xy + np.array([0.0, 2.5 * side])
        cost = self.prices.get(side, 0.0)
        return replace(
            cruise, xy=xy, success=True, fallback=False, cost=cost, message=f"side {side}"
        )


def test_the_cheaper_side_is_chosen_once_and_kept():
    """An obstacle on the path: the guard plans both sides, returns the cheaper one (the
    right, against the static rule's left), and keeps it when the left becomes cheaper."""
    obstacle = CircleObstacle(25.0, 0.0, 1.0)  # within the 30 m the plans reach
    planner = _SidePriced({1: 10.0, -1: 5.0})
    guard = SafetyGuard(planner, STRAIGHT, HALF_WIDTH, CAR)
    first = guard.plan(_request((obstacle,)))
    assert first.message == "side -1"
    assert planner.made == 2
    planner.prices = {1: 1.0, -1: 50.0}
    second = guard.plan(_request((obstacle,), time=0.1))
    assert second.message == "side -1"
    assert planner.made == 3  # the side is known: one plan


def test_an_obstacle_clear_of_the_path_is_planned_on_one_side():
    """An obstacle 3 m beside the path does not block it: one plan, on the static rule's
    side, however the other would be priced."""
    planner = _SidePriced({1: 10.0, -1: 5.0})
    guard = SafetyGuard(planner, STRAIGHT, HALF_WIDTH, CAR)
    plan = guard.plan(_request((CircleObstacle(25.0, -3.0, 1.0),)))
    assert plan.message == "side 1"
    assert planner.made == 1


class _Stuck:
    """In front of an obstacle: on ``stuck_side`` a plan that stands still (its targets at
    8 m/s: it holds back), costing ``prices[stuck_side]``; on the other side one that creeps
    past it 2.5 m aside, costing ``prices[other]``."""

    name = "stuck"

    def __init__(self, stuck_side, prices):
        self.stuck_side, self.prices = stuck_side, prices
        self.made = 0

    def reset(self):
        """Nothing to forget."""

    def snapshot(self):
        return None

    def restore(self, snapshot):
        """Nothing to restore."""

    def plan(self, request):
        self.made += 1
        side = request.obstacles[0].side
        if side == self.stuck_side:
            plan = braking_plan(request, 5.0, "path")
        else:
            creep = braking_plan(request, 0.01, "path")
            plan = replace(creep, xy=creep.xy + np.array([0.0, 2.5 * side]))
        targets = np.full(request.steps, 8.0)
        return replace(
            plan,
            success=True,
            fallback=False,
            cost=self.prices[side],
            speed_target=targets,
            message=f"side {side}",
        )


def test_a_car_standing_in_front_of_the_obstacle_tries_the_other_side():
    """At 0.5 m/s, 9 m before an obstacle on the path (beyond what the standing plan
    reaches), the plan on the static rule's side (the left) holds back: the guard plans the
    right too and takes it when it is cheaper, and keeps the left when it is not."""
    obstacle = CircleObstacle(9.0, 0.0, 0.5)
    cheaper = _Stuck(1, {1: 600.0, -1: 400.0})
    plan = SafetyGuard(cheaper, STRAIGHT, HALF_WIDTH, CAR).plan(_request((obstacle,), speed=0.5))
    assert (plan.message, cheaper.made) == ("side -1", 2)
    dearer = _Stuck(1, {1: 600.0, -1: 900.0})
    plan = SafetyGuard(dearer, STRAIGHT, HALF_WIDTH, CAR).plan(_request((obstacle,), speed=0.5))
    assert (plan.message, dearer.made) == ("side 1", 2)


def test_a_moving_car_does_not_try_the_other_side_of_a_decided_obstacle():
    """At 5 m/s the same holding-back plan is driven as it is: the trial is for a car that
    has (almost) stopped, on one plan."""
    obstacle = CircleObstacle(40.0, 0.0, 0.5)
    planner = _Stuck(1, {1: 600.0, -1: 400.0})
    plan = SafetyGuard(planner, STRAIGHT, HALF_WIDTH, CAR).plan(_request((obstacle,), speed=5.0))
    assert (plan.message, planner.made) == ("side 1", 1)
