"""Which side the car passes each obstacle on, chosen by trying both and then kept (ours).

The static rule (:func:`nearlimit.obstacles.passing_side`: opposite the side the centre sits
on, the inside of the curve when centred) decides from the obstacle's offset alone. For an
obstacle the car cannot pass without moving aside (its circle within the car's half width and
the margin of the path), the safety guard instead plans the request on both sides when the
obstacle first comes within the plan's reach (its arc length ahead is at most the plan's),
and keeps the side of the cheaper plan that passes the check (docs/design.md, pitfall 33). The choice is remembered for the rest of the run, so that the
planner does not switch sides on the way to the obstacle (taking the cheaper side at every
replanning made nlp alternate sides toward an obstacle on random:6 at 16-22 m/s and hit it).

A chosen side is tried again when the car has come almost to a stop in front of the obstacle
with a plan that holds back (:func:`nearlimit.escape.holds_back`): the side is then switched
when the other side's plan passes the check and is cheaper (measured: a side chosen 25-40 m
before the obstacle left the car standing 8 m before it on random:9 and random-moving:50).

An obstacle is known by its circle at t = 0 (:func:`obstacle_key`), so a moving one keeps its
side as it moves.
"""

from __future__ import annotations

from dataclasses import replace

from nearlimit.car import CarGeometry
from nearlimit.obstacles import CircleObstacle, moved
from nearlimit.path import ReferencePath
from nearlimit.planning import PlanRequest

ObstacleKey = tuple[float, float, float]


def obstacle_key(circle: CircleObstacle) -> ObstacleKey:
    """What identifies an obstacle across requests: its centre (m) at t = 0 and radius (m)."""
    return (circle.x, circle.y, circle.radius)


def with_side(request: PlanRequest, index: int, side: int) -> PlanRequest:
    """The request with its obstacle ``index`` (0: the nearest) passed on ``side`` (+1 left,
    -1 right of the path); the same request when it is on that side already."""
    parabola = request.obstacles[index]
    if parabola.side == side:
        return request
    flipped = moved(parabola, parabola.centre, parabola.axis_heading, side=side)
    obstacles = (*request.obstacles[:index], flipped, *request.obstacles[index + 1 :])
    return replace(request, obstacles=obstacles)


def with_sides(request: PlanRequest, sides: dict[ObstacleKey, int]) -> PlanRequest:
    """The request with every obstacle that has a side in ``sides`` passed on it."""
    for index, circle in enumerate(request.obstacle_circles):
        side = sides.get(obstacle_key(circle))
        if side is not None:
            request = with_side(request, index, side)
    return request


def blocks_path(
    circle: CircleObstacle,
    time: float,
    s_hint: float,
    path: ReferencePath,
    car: CarGeometry,
    margin: float,
) -> bool:
    """Whether the car driving along ``path`` would come within ``margin`` (m) of the
    obstacle where it is at ``time`` (s), near arc length ``s_hint`` (m): its circle reaches
    within the car's half width plus ``margin`` of the path, so passing it needs a lateral
    move to one side or the other."""
    _, lateral = path.project(circle.centre_at(time), s_hint=s_hint)
    return abs(float(lateral)) < circle.radius + car.half_width + margin


def blocking(
    request: PlanRequest, path: ReferencePath, car: CarGeometry, margin: float, reach: float
) -> list[int]:
    """The indices of the obstacles of ``request`` ahead of the car within ``reach`` m of arc
    length that block the path (:func:`blocks_path`), nearest first."""
    found = []
    for index, circle in enumerate(request.obstacle_circles):
        ahead = request.obstacle_sigma[index]
        if 0.0 <= ahead <= reach:
            s_hint = request.s0 + ahead
            if blocks_path(circle, request.time, s_hint, path, car, margin):
                found.append(index)
    return found
