"""CommonRoad scenarios (XML, format 2020a) in and out: docs/design.md "CommonRoad scenarios".

:func:`export_commonroad` writes a :class:`~experiments.scenario.Scenario` as a CommonRoad
file: a chain of lanelets along the reference path with the road's half width as their
bounds, static obstacles as circles, moving ones as dynamic obstacles with their predicted
trajectories, and one planning problem (the start state; the goal at the path's end).

:func:`load_commonroad` reads one back, or any CommonRoad file with one planning problem: the
reference is the centre line of the route the CommonRoad route planner finds (trimmed to
run from the start state to the goal), the half width the smallest distance from that centre
line to either bound, and every obstacle the circles that cover its shape. Needs the
``commonroad`` extra; :func:`experiments.scenario.commonroad_support` imports this module
and names the extra when it is missing.
"""

from __future__ import annotations

import itertools
import logging
import math
from pathlib import Path

import numpy as np
import shapely
from commonroad.common.file_reader import CommonRoadFileReader
from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
from commonroad.common.util import Interval
from commonroad.geometry.shape import Circle, Rectangle, Shape
from commonroad.planning.goal import GoalRegion
from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
from commonroad.prediction.prediction import TrajectoryPrediction
from commonroad.scenario.lanelet import Lanelet, LaneletNetwork, LaneletType
from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType, StaticObstacle
from commonroad.scenario.scenario import Location, ScenarioID
from commonroad.scenario.scenario import Scenario as CommonRoadScenario
from commonroad.scenario.state import CustomState, ExtendedPMState, InitialState
from commonroad.scenario.trajectory import Trajectory
from commonroad_route_planner.route_planner import RoutePlanner

from closed_loop.runner import RunConfig
from experiments.scenario import (
    PLANNING_HORIZON,
    Scenario,
    ScenarioError,
    validated_scenario,
)
from nearlimit.obstacles import CircleObstacle, SampledMotion
from nearlimit.path import PathError, ReferencePath

_RUN = RunConfig()
TIME_STEP = _RUN.replan_period  # s, the exported scenario's dt: the closed loop's replanning period
LANELET_LENGTH = 50.0  # m, at most, of each exported lanelet
DECIMALS = 9  # decimal places of every number in the exported XML (a vertex's curvature needs them)
DEFAULT_MU = 1.0  # road friction of an imported scenario (CommonRoad has none): --mu replaces it
SAMPLE_SPACING = 0.05  # m, at most, between an imported path's samples (as nearlimit.path's)
FOLD_TURN = np.radians(120.0)  # rad, a centre line turning more at one vertex folds back
START_OFFSET_LIMIT = 0.5  # m, the imported start position at most this far from the centre line
START_HEADING_LIMIT = 0.1  # rad, the imported start orientation at most this far from it
COVER_ELONGATION = 1.5  # a shape at least this many times as long as wide gets several circles
START_ROTATION_LIMIT = 0.01  # rad/s and rad: the imported start's yaw rate and slip angle, at most


def export_commonroad(scenario: Scenario, path: str | Path) -> None:
    """Write ``scenario`` to ``path`` as a CommonRoad XML file (format 2020a).

    Lanelets: the reference path cut into equal pieces of at most ``LANELET_LENGTH`` m, each
    a lanelet whose centre vertices are the path's own samples (``ReferencePath.s``, every
    0.05 m or less) and whose left and right bounds are the path offset by ``half_width``;
    each is its neighbour's predecessor or successor. Obstacles: a static circle is a StaticObstacle with
    a Circle shape; a moving one a DynamicObstacle with a Circle shape and its predicted
    trajectory (position, orientation and speed of the centre every ``TIME_STEP`` s) over the
    run's time limit plus one planning horizon. The planning problem: the start state (the
    path's start, heading along it, the start speed) and a goal rectangle over the road's
    width and the last ``end_margin`` m of the path either side of its end, reachable until
    the time limit (the scenario's duration, else the closed loop's default).
    """
    time_limit = scenario.duration or _RUN.time_limit
    steps = math.ceil(round((time_limit + PLANNING_HORIZON) / TIME_STEP, 9))
    cr = CommonRoadScenario(
        dt=TIME_STEP,
        scenario_id=ScenarioID(country_id="ZAM", map_name=_map_name(scenario.name)),
        author="nearlimit",
        affiliation="",
        source=f"nearlimit scenario export {scenario.name} ({scenario.source})",
        tags=set(),
    )
    network = LaneletNetwork()
    for lanelet in _lanelets(scenario.path, scenario.half_width):
        network.add_lanelet(lanelet)
    cr.replace_lanelet_network(network)
    times = np.arange(steps + 1) * TIME_STEP
    for obstacle in scenario.obstacles:
        cr.add_objects(_exported_obstacle(obstacle, cr.generate_object_id(), times))
    problem = _planning_problem(scenario, cr.generate_object_id(), round(time_limit / TIME_STEP))
    writer = CommonRoadFileWriter(
        cr,
        PlanningProblemSet([problem]),
        author="nearlimit",
        affiliation="",
        source=cr.source,
        tags=set(),
        location=Location(),
        decimal_precision=DECIMALS,
    )
    # Written beside the target and moved over it: the writer prints when it replaces a file.
    path = Path(path)
    partial = path.with_name(f".{path.name}.partial")
    try:
        partial.unlink(missing_ok=True)
        writer.write_to_file(str(partial), OverwriteExistingFile.ALWAYS, check_validity=True)
        partial.replace(path)
    except OSError as err:
        raise ScenarioError(f"{path}: cannot write the CommonRoad file: {err.strerror}") from None


def _map_name(name: str) -> str:
    """A CommonRoad map name (letters and digits only) from a scenario's name."""
    words = "".join(c if c.isalnum() else " " for c in name).split()
    return "".join(w[:1].upper() + w[1:] for w in words) or "Nearlimit"


def _wrapped(angle) -> np.ndarray:
    """Angles in [-pi, pi), rad."""
    return (np.asarray(angle, dtype=float) + np.pi) % (2 * np.pi) - np.pi


def _lanelets(path: ReferencePath, half_width: float) -> list[Lanelet]:
    pieces = math.ceil(path.length / LANELET_LENGTH)
    cuts = np.searchsorted(path.s, np.linspace(0.0, path.length, pieces + 1)[1:-1])
    ends = [0, *dict.fromkeys(int(c) for c in cuts), len(path.s) - 1]
    lanelets = []
    for i, (first, last) in enumerate(itertools.pairwise(ends)):
        s = path.s[first : last + 1]
        lanelet_id = i + 1
        lanelets.append(
            Lanelet(
                left_vertices=path.offset_point(s, np.full_like(s, half_width)),
                center_vertices=path.xy[first : last + 1],
                right_vertices=path.offset_point(s, np.full_like(s, -half_width)),
                lanelet_id=lanelet_id,
                predecessor=[lanelet_id - 1] if i > 0 else [],
                successor=[lanelet_id + 1] if last < len(path.s) - 1 else [],
                lanelet_type={LaneletType.UNKNOWN},
            )
        )
    return lanelets


def _exported_obstacle(obstacle: CircleObstacle, obstacle_id: int, times: np.ndarray):
    shape = Circle(obstacle.radius)
    if not obstacle.moving:
        state = InitialState(
            position=np.array([obstacle.x, obstacle.y]),
            orientation=0.0,
            velocity=0.0,
            acceleration=0.0,
            yaw_rate=0.0,
            slip_angle=0.0,
            time_step=0,
        )
        return StaticObstacle(obstacle_id, ObstacleType.UNKNOWN, shape, state)
    centres = obstacle.centre_at(times)
    velocity = np.gradient(centres, times, axis=0)
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    heading = _wrapped(np.arctan2(velocity[:, 1], velocity[:, 0]))
    initial = InitialState(
        position=centres[0],
        orientation=float(heading[0]),
        velocity=float(speed[0]),
        acceleration=0.0,
        yaw_rate=0.0,
        slip_angle=0.0,
        time_step=0,
    )
    states = [
        ExtendedPMState(
            time_step=k,
            position=centres[k],
            orientation=float(heading[k]),
            velocity=float(speed[k]),
        )
        for k in range(1, len(times))
    ]
    prediction = TrajectoryPrediction(Trajectory(1, states), shape)
    return DynamicObstacle(obstacle_id, ObstacleType.UNKNOWN, shape, initial, prediction)


def _planning_problem(scenario: Scenario, problem_id: int, goal_step: int) -> PlanningProblem:
    path = scenario.path
    start = InitialState(
        position=path.position(0.0),
        orientation=float(_wrapped(path.heading_at(0.0))),
        velocity=scenario.start_speed,
        acceleration=0.0,
        yaw_rate=0.0,
        slip_angle=0.0,
        time_step=0,
    )
    area = Rectangle(
        length=2 * _RUN.end_margin,
        width=2 * scenario.half_width,
        center=path.position(path.length),
        orientation=float(_wrapped(path.heading_at(path.length))),
    )
    goal = GoalRegion([CustomState(position=area, time_step=Interval(0, goal_step))])
    return PlanningProblem(problem_id, start, goal)


def load_commonroad(path: str | Path, mu: float = DEFAULT_MU) -> Scenario:
    """The scenario of a CommonRoad file (XML), with road friction ``mu`` (CommonRoad has none).

    The file must hold exactly one planning problem. Its route is the CommonRoad route
    planner's shortest one that needs no lane change, from the lanelet of the initial
    position to a goal lanelet (or, without a goal position, the lanes that follow); the
    reference path is that route's centre line (its lanelets' centre vertices, a polyline:
    :func:`_polyline_path`) from the initial position's closest point to the goal position's
    (the route's end without one). The initial state must lie within ``START_OFFSET_LIMIT`` m of the
    centre line and ``START_HEADING_LIMIT`` rad of its direction (the run starts on the
    reference), with a yaw rate and a slip angle of at most ``START_ROTATION_LIMIT`` (it
    starts rolling straight; its acceleration is not a state and is not read); its velocity
    is the start speed. ``half_width`` is the smallest distance from
    the path's samples to either bound of the route's lanelets, to the millimetre. ``duration`` is
    the latest time a goal state allows. Obstacles are circles that cover their shapes
    (:func:`covering_circles`: one, or several along a long shape), in the order of the
    obstacles' ids and, within one, along its long side; a dynamic obstacle's trajectory becomes a
    :class:`~nearlimit.obstacles.SampledMotion`. Every problem is a ScenarioError naming
    the file and what is missing.
    """
    path = Path(path)
    source = str(path)
    cr, problems = _read(path)
    listed = list(problems.planning_problem_dict.values())
    if len(listed) != 1:
        ids = f" ({', '.join(str(p.planning_problem_id) for p in listed)})" if listed else ""
        raise ScenarioError(
            f"{source}: needs exactly one planning problem (nearlimit drives one car), found {len(listed)}{ids}"
        )
    problem = listed[0]
    start = problem.initial_state
    for field in ("position", "orientation", "velocity"):
        if getattr(start, field, None) is None:
            raise ScenarioError(f"{source}: the planning problem's initial state has no {field}")
    for field in ("yaw_rate", "slip_angle"):
        value = getattr(start, field, None) or 0.0
        if not (isinstance(value, int | float) and abs(value) <= START_ROTATION_LIMIT):
            raise ScenarioError(
                f"{source}: the initial state's {field} is {value!r}; the run starts rolling straight (at most {START_ROTATION_LIMIT} in rad/s or rad)"
            )
    reference, half_width = _reference(cr, problem, source)
    start_step = int(start.time_step)
    listed_obstacles = sorted(
        (*cr.static_obstacles, *cr.dynamic_obstacles), key=lambda o: o.obstacle_id
    )
    obstacles = tuple(
        circle
        for o in listed_obstacles
        for circle in _imported_obstacles(o, cr.dt, start_step, source)
    )
    for kind, found in (
        ("environment", cr.environment_obstacle),
        ("phantom", cr.phantom_obstacle),
    ):
        if found:
            raise ScenarioError(
                f"{source}: {len(found)} {kind} obstacle(s) (id {found[0].obstacle_id}): nearlimit reads static and dynamic obstacles only"
            )
    return validated_scenario(
        Scenario(
            name=path.stem,
            mu=mu,
            start_speed=float(start.velocity),
            path=reference,
            obstacles=obstacles,
            duration=_duration(problem, cr.dt, start_step),
            source=source,
            half_width=half_width,
        )
    )


def _reference(cr, problem, source: str) -> tuple[ReferencePath, float]:
    """The reference path along the route from the start to the goal, and the road's half
    width there (m): the smallest distance from the path's samples to either bound, to the
    millimetre (an exported curve's bound chords come closer than its offset by micrometres)."""
    centre, left, right = _route_lines(cr, problem, source)
    s_start = _start_arc_length(centre, problem.initial_state, source)
    s_end = _goal_arc_length(centre, problem, s_start, source)
    reference = _polyline_path(np.asarray(centre.coords), s_start, s_end, source)
    points = shapely.points(reference.xy)
    nearest = min(_nearest_distance(points, bound) for bound in (left, right))
    return reference, round(nearest, 3)


def _nearest_distance(points, line) -> float:
    """The smallest distance from shapely ``points`` to a LineString, m (its segments in an
    STR tree: shapely.distance on a long line is quadratic)."""
    coords = np.asarray(line.coords)
    segments = shapely.STRtree(shapely.linestrings(np.stack([coords[:-1], coords[1:]], axis=1)))
    _, distance = segments.query_nearest(points, return_distance=True)
    return float(distance.min())


def _polyline_path(
    vertices: np.ndarray, s_start: float, s_end: float, source: str
) -> ReferencePath:
    """The centre line (n, 2) m as a ReferencePath from arc length s_start to s_end (m): the
    polyline itself (samples at its vertices and every ``SAMPLE_SPACING`` m along longer
    chords), heading and curvature at each vertex those of the circle through it and its two
    neighbours (exact on vertices drawn on arcs and straights; in between, linear in s)."""
    chord = np.diff(vertices, axis=0)
    keep = np.concatenate([[True], np.hypot(chord[:, 0], chord[:, 1]) > 1e-9])
    vertices = vertices[keep]
    if len(vertices) < 3:
        raise ScenarioError(f"{source}: the route's centre line has fewer than 3 distinct vertices")
    chord = np.diff(vertices, axis=0)
    length = np.hypot(chord[:, 0], chord[:, 1])
    direction = np.unwrap(np.arctan2(chord[:, 1], chord[:, 0]))
    turn = np.diff(direction)
    if np.any(np.abs(turn) > FOLD_TURN):
        i = int(np.argmax(np.abs(turn) > FOLD_TURN)) + 1
        raise ScenarioError(
            f"{source}: the route's centre line folds back at ({vertices[i, 0]:.2f}, {vertices[i, 1]:.2f}), turning {np.degrees(abs(turn[i - 1])):.0f} deg"
        )
    span = np.hypot(*(vertices[2:] - vertices[:-2]).T)
    inner_heading = direction[:-1] + turn / 2
    inner_curvature = 2.0 * np.sin(turn) / span  # Menger: 1 / the circumradius, signed
    heading = np.concatenate([[direction[0]], inner_heading, [direction[-1]]])
    curvature = np.concatenate([[inner_curvature[0]], inner_curvature, [inner_curvature[-1]]])
    s_vertex = np.concatenate([[0.0], np.cumsum(length)])
    steps = np.maximum(np.ceil(length / SAMPLE_SPACING - 1e-6).astype(int), 1)
    dense = np.concatenate(
        [
            np.linspace(a, b, n, endpoint=False)
            for a, b, n in zip(s_vertex[:-1], s_vertex[1:], steps, strict=True)
        ]
    )
    inside = dense[(dense > s_start + 1e-9) & (dense < s_end - 1e-9)]
    s = np.concatenate([[s_start], inside, [s_end]])
    xy = np.column_stack([np.interp(s, s_vertex, vertices[:, i]) for i in (0, 1)])
    try:
        return ReferencePath(
            s - s_start, xy, np.interp(s, s_vertex, heading), np.interp(s, s_vertex, curvature)
        )
    except PathError as err:
        raise ScenarioError(f"{source}: the route's centre line: {err}") from None


def _read(path: Path):
    try:
        return CommonRoadFileReader(str(path)).open()
    except Exception as err:  # lxml, the reader's asserts: a file it cannot read
        raise ScenarioError(
            f"{path}: not a readable CommonRoad file: {type(err).__name__}: {err}"
        ) from None


def _route_lines(cr, problem, source: str):
    """(centre, left, right) shapely LineStrings of the shortest route without a lane change."""
    network = cr.lanelet_network
    try:
        routes = RoutePlanner(network, problem, logging_level=logging.CRITICAL).plan_routes()
    except ValueError as err:  # the route planner's own words: no start lanelet, no route
        raise ScenarioError(f"{source}: no route for the planning problem: {err}") from None
    lanes = []
    for route in routes:
        ids = list(route.lanelet_ids)
        if ids and all(
            b in network.find_lanelet_by_id(a).successor for a, b in itertools.pairwise(ids)
        ):
            lanes.append(ids)
    if not lanes:
        shown = " -> ".join(str(i) for i in routes[0].lanelet_ids)
        raise ScenarioError(
            f"{source}: every route needs a lane change (e.g. lanelets {shown}); nearlimit follows one lane"
        )
    merged = [_merged(network, ids) for ids in lanes]
    lane = min(merged, key=lambda m: shapely.LineString(m.center_vertices).length)
    return tuple(
        shapely.LineString(v)
        for v in (lane.center_vertices, lane.left_vertices, lane.right_vertices)
    )


def _merged(network, ids: list[int]) -> Lanelet:
    """The lanelets ``ids`` (each the previous one's successor) as one lanelet."""
    lane = network.find_lanelet_by_id(ids[0])
    for lanelet_id in ids[1:]:
        lane = Lanelet.merge_lanelets(lane, network.find_lanelet_by_id(lanelet_id))
    return lane


def _heading_along(line, s: float) -> float:
    """Direction of a polyline at arc length s, rad (of the chord over +-0.5 m)."""
    a = np.asarray(line.interpolate(max(s - 0.5, 0.0)).coords[0])
    b = np.asarray(line.interpolate(min(s + 0.5, line.length)).coords[0])
    return float(np.arctan2(b[1] - a[1], b[0] - a[0]))


def _start_arc_length(centre, start, source: str) -> float:
    """Arc length of the initial position's closest point on the centre line, m (checked)."""
    position = (
        np.asarray(start.position, dtype=float) if isinstance(start.position, np.ndarray) else None
    )
    if position is None or position.shape != (2,):
        raise ScenarioError(
            f"{source}: the initial state's position must be a point, got {start.position!r}"
        )
    if not isinstance(start.orientation, int | float) or not isinstance(
        start.velocity, int | float
    ):
        raise ScenarioError(
            f"{source}: the initial state's orientation and velocity must be numbers, not intervals"
        )
    if start.velocity < 0:
        raise ScenarioError(f"{source}: the initial velocity must be >= 0, got {start.velocity}")
    point = shapely.Point(position)
    s = float(centre.project(point))
    offset = float(centre.distance(point))
    if offset > START_OFFSET_LIMIT:
        raise ScenarioError(
            f"{source}: the initial position is {offset:.2f} m from the route's centre line (at most {START_OFFSET_LIMIT} m: the run starts on it)"
        )
    error = float(_wrapped(start.orientation - _heading_along(centre, s)))
    if abs(error) > START_HEADING_LIMIT:
        raise ScenarioError(
            f"{source}: the initial orientation is {error:.2f} rad off the route's direction (at most {START_HEADING_LIMIT} rad: the run starts along it)"
        )
    return s


def _goal_arc_length(centre, problem, s_start: float, source: str) -> float:
    """Arc length where the reference ends: the nearest goal position's closest point ahead
    of the start, or the route's end when no goal state has a position, m."""
    goals = [
        state.position
        for state in problem.goal.state_list
        if getattr(state, "position", None) is not None
    ]
    if not goals:
        return float(centre.length)
    ahead = [
        s
        for s in (float(centre.project(_shape_geometry(g).centroid)) for g in goals)
        if s > s_start
    ]
    if not ahead:
        raise ScenarioError(f"{source}: no goal position lies ahead of the start along the route")
    return min(ahead)


def _duration(problem, dt: float, start_step: int) -> float | None:
    """The latest time a goal state allows, s from the start (None when no state bounds it)."""
    ends = []
    for state in problem.goal.state_list:
        step = getattr(state, "time_step", None)
        if step is not None:
            ends.append(step.end if isinstance(step, Interval) else step)
    return (max(ends) - start_step) * dt if ends else None


def _shape_geometry(shape: Shape):
    """A shapely geometry of any CommonRoad shape (a group as the union of its shapes)."""
    members = getattr(shape, "shapes", None)
    if members is not None:
        return shapely.union_all([_shape_geometry(m) for m in members])
    return shape.shapely_object


def covering_circles(shape: Shape, where: str) -> list[tuple[np.ndarray, float]]:
    """[(centre (2,) m, radius m), ...]: circles that together cover ``shape``, in the shape's
    own frame.

    A Circle is itself. Any other shape (a Rectangle, a Polygon, a ShapeGroup) whose minimum
    rotated rectangle (shapely's ``oriented_envelope``) is at least ``COVER_ELONGATION`` times
    as long as it is wide is covered by n = ceil(length / width) equal circles along that
    rectangle, each the circumscribed circle of its share (a 4.5 m x 2 m car: three of
    1.25 m, 0.25 m beyond its sides, where one would be 2.46 m and reach 1.46 m beyond them);
    a rounder one, or one without area (a segment), gets its smallest enclosing circle
    (``minimum_bounding_circle``). ScenarioError when the shape is empty or a point.
    """
    if isinstance(shape, Circle):
        return [(np.asarray(shape.center, dtype=float), float(shape.radius))]
    geometry = _shape_geometry(shape)
    radius = float(shapely.minimum_bounding_radius(geometry)) if not geometry.is_empty else 0.0
    if not radius > 0:
        raise ScenarioError(
            f"{where}: its {type(shape).__name__} shape is empty; no circle covers it"
        )
    envelope = shapely.oriented_envelope(geometry)
    if not isinstance(envelope, shapely.Polygon):  # a shape without area: a segment
        return [_enclosing_circle(geometry, radius)]
    corners = np.asarray(envelope.exterior.coords)[:4]
    sides = np.diff(corners[:3], axis=0)  # two adjacent sides of the envelope
    lengths = np.hypot(*sides.T)
    long_side, width = sides[np.argmax(lengths)], float(lengths.min())
    length = float(lengths.max())
    if not (width > 0 and length >= COVER_ELONGATION * width * (1 - 1e-9)):
        return [_enclosing_circle(geometry, radius)]
    count = math.ceil(length / width - 1e-9)
    middle = corners.mean(axis=0)
    fractions = (np.arange(count) + 0.5) / count - 0.5  # along the long side
    share_radius = float(math.hypot(length / (2 * count), width / 2))
    return [(middle + f * long_side, share_radius) for f in fractions]


def _enclosing_circle(geometry, radius: float) -> tuple[np.ndarray, float]:
    """(centre (2,) m, ``radius`` m): the smallest circle enclosing ``geometry``."""
    centre = shapely.minimum_bounding_circle(geometry).centroid
    return np.array([centre.x, centre.y]), radius


def _placed(state, local: np.ndarray, where: str) -> np.ndarray:
    """Ground-frame centre (2,) m of a shape point ``local`` (2,) for an obstacle state."""
    position = getattr(state, "position", None)
    if not isinstance(position, np.ndarray) or position.shape != (2,):
        raise ScenarioError(
            f"{where}: its state at time step {state.time_step} has no exact position"
        )
    if not np.any(local):
        return np.asarray(position, dtype=float)
    heading = getattr(state, "orientation", None)
    if not isinstance(heading, int | float):
        raise ScenarioError(
            f"{where}: its shape is off its reference point, and its state at time step {state.time_step} has no exact orientation"
        )
    c, s = math.cos(heading), math.sin(heading)
    return position + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])


def _imported_obstacles(obstacle, dt: float, start_step: int, source: str) -> list[CircleObstacle]:
    """The circles of one CommonRoad obstacle (:func:`covering_circles`), each placed, and
    moving, with the obstacle's states."""
    where = f"{source}: obstacle {obstacle.obstacle_id}"
    circles = covering_circles(obstacle.obstacle_shape, where)
    if isinstance(obstacle, StaticObstacle):
        placed = [_placed(obstacle.initial_state, local, where) for local, _ in circles]
        return [
            CircleObstacle(float(x), float(y), r)
            for (x, y), (_, r) in zip(placed, circles, strict=True)
        ]
    prediction = obstacle.prediction
    if not isinstance(prediction, TrajectoryPrediction):
        kind = "no prediction" if prediction is None else f"a {type(prediction).__name__}"
        raise ScenarioError(
            f"{where}: a dynamic obstacle with {kind}; nearlimit needs its predicted trajectory (a TrajectoryPrediction)"
        )
    states = [obstacle.initial_state, *prediction.trajectory.state_list]
    times = np.array([(state.time_step - start_step) * dt for state in states], dtype=float)
    imported = []
    for local, radius in circles:
        centres = np.array([_placed(state, local, where) for state in states])
        try:
            motion = SampledMotion(times, centres)
        except ValueError as err:
            raise ScenarioError(f"{where}: its trajectory: {err}") from None
        x, y = motion.centre_at(0.0)
        imported.append(CircleObstacle(float(x), float(y), radius, trajectory=motion))
    return imported
