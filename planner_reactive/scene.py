"""The reactive planner's world for one request, as CommonRoad objects in the local frame.

- The reference: the path's own points from ``behind`` m before s0 to past the farthest a sample
  can reach (continued straight past the path's end), every ``reference_spacing`` m, as a
  ``commonroad_rp`` curvilinear coordinate system (``CoordinateSystem`` with ``commonroad_clcs``'s
  default pre-processing: resampled every 1 m, no smoothing, so the reference stays ours).
- The collision checker (``commonroad_dc.pycrcc``): each obstacle circle grown by the margin,
  static ones as one circle, moving ones as a time-variant object of circles at their predicted
  centres (:meth:`nearlimit.obstacles.CircleObstacle.centre_at`) at each of the planner's time
  steps; the road as one lanelet of half width ``half_width - margin`` about the reference,
  whose boundary (``commonroad_dc``'s ``create_road_boundary_obstacle``, oriented rectangles on
  the lanelet's outline) the car may not touch. The reactive planner checks the car as its
  footprint rectangle (length x width about the centre of gravity, turned to its heading;
  ``ReactivePlanner._check_collision_traj_sample``), so the circles are not grown by the car:
  only by the margin.

The CommonRoad packages are imported inside the functions: the project runs without them.
"""

from __future__ import annotations

import numpy as np

from nearlimit.path import ReferencePath
from nearlimit.planning import PlanRequest
from planner_reactive.frame import LocalFrame


def reference_points(path: ReferencePath, s_start: float, s_end: float, spacing: float):
    """Arc lengths (n,) m from ``s_start`` to ``s_end`` at most ``spacing`` m apart and the
    path's points (n, 2) m there (continued straight past its ends)."""
    count = max(int(np.ceil((s_end - s_start) / spacing)), 2) + 1
    s = np.linspace(s_start, s_end, count)
    return s, path.extended_offset_point(s)


def coordinate_system(points: np.ndarray):
    """``commonroad_rp``'s curvilinear coordinate system along ``points`` (n, 2) m."""
    from commonroad_clcs.config import CLCSParams
    from commonroad_rp.utility.utils_coordinate_system import CoordinateSystem

    return CoordinateSystem(points, preprocess_reference=True, clcs_params=CLCSParams())


def road_boundary(left: np.ndarray, centre: np.ndarray, right: np.ndarray, dt: float):
    """The outline of the lanelet with borders ``left``, ``right`` and ``centre`` line (n, 2) m
    as ``commonroad_dc`` collision objects (a ``ShapeGroup``)."""
    from commonroad.scenario.lanelet import Lanelet
    from commonroad.scenario.scenario import Scenario
    from commonroad_dc.boundary.boundary import create_road_boundary_obstacle

    scenario = Scenario(dt=dt)
    scenario.add_objects(Lanelet(left, centre, right, 1))
    _, boundary = create_road_boundary_obstacle(scenario)
    return boundary


def collision_checker(
    request: PlanRequest,
    frame: LocalFrame,
    dt: float,
    steps: int,
    margin: float,
    road: tuple[np.ndarray, np.ndarray, np.ndarray] | None,
):
    """A ``pycrcc.CollisionChecker`` in ``frame`` with the request's obstacles (those left
    behind too: its samples are checked against circles, not parabolas) grown by
    ``margin`` m, at time step i = 0..``steps`` being ``request.time + i dt`` s, and the
    outline of ``road`` (left border, centre line, right border, (n, 2) m each, in ``frame``)
    when given."""
    import commonroad_dc.pycrcc as pycrcc

    checker = pycrcc.CollisionChecker()
    times = request.time + dt * np.arange(steps + 1)
    for circle in request.obstacle_circles + request.passed_circles:
        radius = circle.radius + margin
        if not circle.moving:
            x, y = frame.to_local(circle.centre_at(request.time))
            checker.add_collision_object(pycrcc.Circle(radius, float(x), float(y)))
            continue
        moving = pycrcc.TimeVariantCollisionObject(0)
        for x, y in frame.to_local(circle.centre_at(times)):
            moving.append_obstacle(pycrcc.Circle(radius, float(x), float(y)))
        checker.add_collision_object(moving)
    if road is not None:
        checker.add_collision_object(road_boundary(*road, dt))
    return checker
