"""CommonRoad scenarios in and out: our export read back by commonroad-io's own reader, a file
written by hand in the 2020a format (tests/data/handwritten_2020a.xml), the export -> import
round trip, errors that name what is missing, and the core without the commonroad extra."""

from __future__ import annotations

import importlib.util
import itertools
import json
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import experiments
from experiments.cli import main
from experiments.random_scenario import random_scenario
from experiments.scenario import ScenarioError, load_scenario, parse_scenario
from nearlimit.envelope import identified_envelope
from nearlimit.obstacles import CircleObstacle, PathMotion, SampledMotion
from nearlimit.path import ReferencePath, Straight
from nearlimit.qss import qss_profile

HANDWRITTEN = Path(__file__).parent / "data" / "handwritten_2020a.xml"
DT = 0.1  # s, the exported time step (the closed loop's replanning period)
needs_commonroad = pytest.mark.skipif(
    importlib.util.find_spec("commonroad") is None
    or importlib.util.find_spec("commonroad_route_planner") is None,
    reason='the commonroad extra\'s packages are not installed (README "CommonRoad")',
)


# ---------------------------------------------------------------- sampled motions (no extra)


def test_a_sampled_motion_is_linear_between_samples_and_held_outside_them():
    motion = SampledMotion(
        np.array([1.0, 2.0, 4.0]), np.array([[0.0, 0.0], [2.0, 1.0], [2.0, 5.0]])
    )
    assert motion.centre_at(1.5) == pytest.approx([1.0, 0.5])
    assert motion.centre_at(3.0) == pytest.approx([2.0, 3.0])
    assert motion.centre_at(np.array([0.0, 1.0, 9.0])) == pytest.approx(
        np.array([[0.0, 0.0], [0.0, 0.0], [2.0, 5.0]])
    )
    obstacle = CircleObstacle(0.0, 0.0, 0.5, trajectory=motion)
    assert obstacle.moving and obstacle.centre_at(2.0) == pytest.approx([2.0, 1.0])
    assert motion.centre_at(np.zeros((3, 2))).shape == (3, 2, 2)


@pytest.mark.parametrize(
    ("times", "centres", "message"),
    [
        ([0.0, 1.0, 1.0], [[0, 0], [1, 0], [2, 0]], "increase strictly"),
        ([0.0], [[0, 0]], "n >= 2"),
        ([0.0, 1.0], [[0, 0], [1, 0], [2, 0]], "n >= 2"),
        ([0.0, 1.0], [[0, 0], [np.nan, 0]], "finite"),
    ],
)
def test_a_sampled_motion_refuses_bad_samples(times, centres, message):
    with pytest.raises(ValueError, match=message):
        SampledMotion(np.array(times), np.array(centres, dtype=float))


def test_an_obstacle_moves_one_way_only():
    motion = SampledMotion(np.array([0.0, 1.0]), np.array([[0.0, 0.0], [1.0, 0.0]]))
    path = ReferencePath.from_segments([Straight(50.0)])
    with pytest.raises(ValueError, match="one way"):
        CircleObstacle(0.0, 0.0, 1.0, vx=1.0, trajectory=motion)
    with pytest.raises(ValueError, match="one way"):
        CircleObstacle(0.0, 0.0, 1.0, along=PathMotion(path, 0.0, 0.0, 2.0), trajectory=motion)


# ---------------------------------------------------------------- without the extra


def test_without_the_extra_commonroad_files_say_what_to_install_and_the_rest_works(
    monkeypatch, tmp_path, capsys
):
    monkeypatch.setitem(sys.modules, "commonroad", None)  # importing it fails, as uninstalled
    monkeypatch.delitem(sys.modules, "experiments.commonroad_scenario", raising=False)
    monkeypatch.delattr(experiments, "commonroad_scenario", raising=False)
    xml = tmp_path / "road.xml"
    xml.write_text(HANDWRITTEN.read_text())
    install = "need the packages of the commonroad extra (pyproject.toml), installed after nearlimit in a pip call of their own"
    with pytest.raises(ScenarioError, match=re.escape(install)):
        load_scenario(xml)
    out = tmp_path / "out.xml"
    assert main(["scenario", "export", "paper-lap", "--commonroad", str(out)]) == 2
    assert install in capsys.readouterr().err
    assert not out.exists()
    run = ["run", str(xml), "--planner", "qss-tracker", "--time-limit", "1", "--out", str(tmp_path)]
    assert main(run) == 2
    assert install in capsys.readouterr().err
    assert len(load_scenario("paper-obstacles").obstacles) == 6  # TOML scenarios need nothing


# ---------------------------------------------------------------- export, read back by commonroad-io


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """(scenario, file) for paper-obstacles and a random scenario with moving obstacles,
    written by `nearlimit scenario export`."""
    if importlib.util.find_spec("commonroad") is None:
        pytest.skip('the commonroad extra\'s packages are not installed (README "CommonRoad")')
    folder = tmp_path_factory.mktemp("commonroad")
    random_toml = folder / "random-7-moving.toml"
    from experiments.random_scenario import write_scenario_toml

    write_scenario_toml(random_scenario(7, moving=True), random_toml, header="random 7 moving")
    out = {}
    for name, source in (("paper-obstacles", "paper-obstacles"), ("random-7-moving", random_toml)):
        path = folder / f"{name}.xml"
        assert main(["scenario", "export", str(source), "--commonroad", str(path)]) == 0
        out[name] = (load_scenario(source), path)
    return out


def _read(path):
    from commonroad.common.file_reader import CommonRoadFileReader

    return CommonRoadFileReader(str(path)).open()


@needs_commonroad
@pytest.mark.parametrize("name", ["paper-obstacles", "random-7-moving"])
def test_the_exported_lanelets_follow_the_path_with_the_half_width_as_bounds(exported, name):
    scenario, path = exported[name]
    cr, _ = _read(path)
    assert cr.dt == pytest.approx(DT)
    lanelets = sorted(cr.lanelet_network.lanelets, key=lambda lanelet: lanelet.lanelet_id)
    assert len(lanelets) >= 2
    for before, after in itertools.pairwise(lanelets):
        assert after.lanelet_id in before.successor and before.lanelet_id in after.predecessor
        assert before.center_vertices[-1] == pytest.approx(after.center_vertices[0], abs=1e-6)
    reference = scenario.path
    centre = np.concatenate([lanelet.center_vertices for lanelet in lanelets])
    s, lateral = reference.project(centre, s_hint=None)
    assert np.abs(lateral).max() < 1e-5
    assert s[0] == pytest.approx(0.0, abs=1e-5) and s[-1] == pytest.approx(
        reference.length, abs=1e-5
    )
    # the vertices are the path's own samples
    assert centre[np.r_[True, np.any(np.diff(centre, axis=0) != 0, axis=1)]] == pytest.approx(
        reference.xy, abs=1e-9
    )
    for side, bound in ((1.0, "left_vertices"), (-1.0, "right_vertices")):
        points = np.concatenate([getattr(lanelet, bound) for lanelet in lanelets])
        heading, away = reference.heading_at(s), points - reference.position(s)
        offset = np.cos(heading) * away[:, 1] - np.sin(heading) * away[:, 0]  # left positive
        assert offset == pytest.approx(side * scenario.half_width * np.ones_like(offset), abs=1e-5)


@needs_commonroad
@pytest.mark.parametrize("name", ["paper-obstacles", "random-7-moving"])
def test_the_exported_obstacles_stand_where_ours_are_predicted(exported, name):
    from commonroad.geometry.shape import Circle

    scenario, path = exported[name]
    cr, _ = _read(path)
    static = {o.obstacle_id: o for o in cr.static_obstacles}
    dynamic = {o.obstacle_id: o for o in cr.dynamic_obstacles}
    ids = sorted([*static, *dynamic])
    assert len(ids) == len(scenario.obstacles)
    last_step = math.ceil((120.0 + 3.0) / DT - 1e-9)  # the time limit plus one planning horizon
    for obstacle_id, ours in zip(ids, scenario.obstacles, strict=True):
        theirs = static.get(obstacle_id) or dynamic[obstacle_id]
        assert isinstance(theirs.obstacle_shape, Circle)
        assert theirs.obstacle_shape.radius == pytest.approx(ours.radius, abs=1e-6)
        assert (obstacle_id in dynamic) == ours.moving
        if not ours.moving:
            assert theirs.initial_state.position == pytest.approx([ours.x, ours.y], abs=1e-6)
            continue
        states = {0: theirs.initial_state} | {
            st.time_step: st for st in theirs.prediction.trajectory.state_list
        }
        assert max(states) == last_step and sorted(states) == list(range(last_step + 1))
        for k in (0, 1, 37, 250, 1000, last_step - 1):
            t = k * DT
            centre = ours.centre_at(t)
            assert states[k].position == pytest.approx(centre, abs=2e-6)
            # speed and direction of motion, by a central difference over 1 ms
            step = (ours.centre_at(t + 1e-3) - ours.centre_at(t - 1e-3)) / 2e-3
            assert states[k].velocity == pytest.approx(np.hypot(*step), rel=1e-3, abs=1e-4)
            heading = math.atan2(step[1], step[0])
            assert math.remainder(states[k].orientation - heading, 2 * math.pi) == pytest.approx(
                0.0, abs=1e-2
            )


@needs_commonroad
@pytest.mark.parametrize("name", ["paper-obstacles", "random-7-moving"])
def test_the_planning_problem_starts_at_the_path_start_and_ends_at_its_end(exported, name):
    from commonroad.geometry.shape import Rectangle

    scenario, path = exported[name]
    _, problems = _read(path)
    (problem,) = problems.planning_problem_dict.values()
    start = problem.initial_state
    reference = scenario.path
    assert start.position == pytest.approx(reference.position(0.0), abs=1e-6)
    assert start.orientation == pytest.approx(float(reference.heading_at(0.0)), abs=1e-6)
    assert start.velocity == pytest.approx(scenario.start_speed)
    (goal,) = problem.goal.state_list
    assert isinstance(goal.position, Rectangle)
    assert goal.position.center == pytest.approx(reference.position(reference.length), abs=1e-6)
    assert goal.position.width == pytest.approx(2 * scenario.half_width)
    assert (goal.time_step.start, goal.time_step.end) == (0, 1200)  # 120 s, the run's default


@needs_commonroad
def test_a_scenario_duration_is_the_goal_time_and_the_trajectories_cover_it(tmp_path):
    from experiments.commonroad_scenario import export_commonroad

    toml = {
        "duration": 40.0,
        "half_width": 3.5,
        "segment": [{"kind": "straight", "length": 100.0}],
        "obstacle": [{"s": 40.0, "offset": 1.0, "radius": 0.5, "speed": 4.0}],
    }
    scenario = parse_scenario(toml, "short", "short")
    export_commonroad(scenario, tmp_path / "short.xml")
    cr, problems = _read(tmp_path / "short.xml")
    (problem,) = problems.planning_problem_dict.values()
    assert problem.goal.state_list[0].time_step.end == 400
    (car,) = cr.dynamic_obstacles
    final = car.prediction.trajectory.state_list[-1]
    assert final.time_step == 430
    assert final.position == pytest.approx([40.0 + 4.0 * 43.0, 1.0], abs=1e-6)  # straight on
    assert final.velocity == pytest.approx(4.0)
    assert final.orientation == pytest.approx(0.0, abs=1e-9)


# ---------------------------------------------------------------- the round trip


@needs_commonroad
@pytest.mark.parametrize("name", ["paper-obstacles", "random-7-moving"])
def test_export_then_import_gives_the_same_scenario(exported, name):
    scenario, path = exported[name]
    back = load_scenario(path)  # the .xml path goes to the CommonRoad reader
    assert back.name == scenario.name  # the file's stem
    assert (back.mu, back.start_speed, back.duration) == (1.0, scenario.start_speed, 120.0)
    assert back.half_width == scenario.half_width  # to the millimetre
    ours, theirs = scenario.path, back.path
    # The same samples; arc length is summed along the chords (shorter than the arcs by
    # micrometres); heading and curvature are the circle's through each sample and its
    # neighbours: the same on arcs and straights, between the two where they meet.
    assert theirs.xy == pytest.approx(ours.xy, abs=2e-9)
    assert np.abs(theirs.s - ours.s).max() < 1e-4
    turned = np.remainder(theirs.heading - ours.heading + np.pi, 2 * np.pi) - np.pi
    assert np.abs(turned).max() < 2e-3
    curvature_error = np.abs(theirs.curvature - ours.curvature)
    assert np.count_nonzero(curvature_error > 1e-4) <= 2 * 7  # at the segments' joins only
    assert curvature_error.max() <= np.abs(np.diff(ours.curvature)).max() + 1e-4
    assert len(back.obstacles) == len(scenario.obstacles)
    samples = np.arange(0.0, 123.0, DT)
    between = samples + DT / 2
    for o, b in zip(scenario.obstacles, back.obstacles, strict=True):
        assert b.radius == pytest.approx(o.radius, abs=1e-6)
        assert b.moving == o.moving
        assert np.abs(b.centre_at(samples) - o.centre_at(samples)).max() < 2e-6
        # between samples the import interpolates linearly: within the chord's sagitta on a curve
        assert np.abs(b.centre_at(between) - o.centre_at(between)).max() < 1e-2


# ---------------------------------------------------------------- a file written by hand


def _trajectory_centre(k: int) -> np.ndarray:
    """The hand-written car's covering centre at time step k: its reference point (40 + 0.5 k
    cos h, 2.25 + 0.5 k sin h), h = -0.04 rad, plus its rectangle's centre 1 m ahead of it."""
    h = -0.04
    return np.array([40.0 + (0.5 * k + 1.0) * math.cos(h), 2.25 + (0.5 * k + 1.0) * math.sin(h)])


@needs_commonroad
def test_a_handwritten_file_gives_its_route_width_start_goal_and_time():
    scenario = load_scenario(HANDWRITTEN)
    assert scenario.name == "handwritten_2020a" and scenario.mu == 1.0
    assert (scenario.start_speed, scenario.duration) == (8.0, pytest.approx(30.0))
    # Narrowest at the goal, 25 m into the last straight, whose bounds close from 3.75 m to 3.0 m
    # over 50 m: 3.375 m across, measured square to the bound, to the millimetre.
    assert scenario.half_width == round(3.375 / math.hypot(1.0, 0.75 / 50.0), 3)
    reference = scenario.path
    assert reference.position(0.0) == pytest.approx([5.0, 0.25], abs=1e-6)
    assert float(reference.heading_at(0.0)) == pytest.approx(0.0, abs=1e-6)
    assert reference.position(reference.length) == pytest.approx([112.8562, 32.4991], abs=1e-4)
    chord = 2 * 49.75 * math.sin(math.radians(2.5))  # the arc drawn as nine 5 deg chords
    assert reference.length == pytest.approx(55.0 + 9 * chord + 25.0, abs=0.02)
    # The centre polyline (the midpoints of the bounds): the straight at y = 0.25, the arc's
    # vertices at radius 49.75 m, the last straight. The path is that polyline; its curvature
    # the arc's between the arc's vertices (away from the ones where it meets the straights).
    arc = [math.radians(-90 + 5 * k) for k in range(10)]
    vertices = [(5.0, 0.25)] + [(60 + 49.75 * math.cos(a), 50 + 49.75 * math.sin(a)) for a in arc]
    polyline = shapely.LineString([*vertices, (112.8562, 32.4991)])
    assert shapely.distance(shapely.points(reference.xy), polyline).max() < 1e-4
    assert np.abs(reference.xy[reference.s < 55.0, 1] - 0.25).max() < 1e-9
    assert np.diff(reference.s).max() <= 0.05 + 1e-9
    between = (reference.s > 55.0 + chord) & (reference.s < 55.0 + 8 * chord)
    assert reference.curvature[between] == pytest.approx(1 / 49.75, rel=2e-3)
    assert np.abs(reference.curvature[reference.s < 55.0 - 20.0]).max() < 1e-9


@needs_commonroad
def test_a_handwritten_file_gives_circles_that_cover_each_shape():
    obstacles = load_scenario(HANDWRITTEN).obstacles  # in the order of their ids
    parked, debris, car = obstacles[:3], obstacles[3], obstacles[4:]
    # a 4.5 m x 2 m rectangle: ceil(4.5 / 2) = 3 circles along it, each around 1.5 m x 2 m
    centres = sorted((o.x, o.y) for o in parked)  # the order along it is shapely's
    assert centres == pytest.approx([(28.5, -1.5), (30.0, -1.5), (31.5, -1.5)])
    for o in parked:
        assert o.radius == pytest.approx(math.hypot(0.75, 1.0)) and not o.moving
    # the triangle (-1, -0.5), (1, -0.5), (0, 1), turned by pi/8 (2 m x 1.5 m, round enough
    # for one circle): its circumcircle (acute), centre (0, -1/12) in its own frame, radius 13/12
    where = np.array(
        [60 + 48.75 * math.cos(math.radians(-67.5)), 50 + 48.75 * math.sin(math.radians(-67.5))]
    )
    turn = math.pi / 8
    centre = where + (-1 / 12) * np.array([-math.sin(turn), math.cos(turn)])
    assert (debris.x, debris.y) == pytest.approx(tuple(centre), abs=2e-4)
    assert debris.radius == pytest.approx(13 / 12, rel=1e-6) and not debris.moving
    # a 4 m x 1.8 m car whose rectangle sits 1 m ahead of its reference point, on its
    # trajectory: three circles around 4/3 m x 1.8 m shares, the middle one on its centre
    middle = car[1]  # the three in a row along the car, whichever end shapely starts at
    assert all(o.moving and o.radius == pytest.approx(math.hypot(2 / 3, 0.9)) for o in car)
    for k in (0, 7, 20):
        assert middle.centre_at(k * DT) == pytest.approx(_trajectory_centre(k), abs=2e-4)
        ends = [o.centre_at(k * DT) - middle.centre_at(k * DT) for o in (car[0], car[2])]
        assert np.hypot(*np.transpose(ends)) == pytest.approx([4 / 3, 4 / 3], abs=2e-4)
        assert ends[0] == pytest.approx(-ends[1], abs=2e-4)
    assert middle.centre_at(0.35) == pytest.approx(
        (_trajectory_centre(3) + _trajectory_centre(4)) / 2, abs=2e-4
    )
    assert middle.centre_at(5.0) == pytest.approx(_trajectory_centre(20), abs=2e-4)  # held


@needs_commonroad
@settings(deadline=None)
@given(
    length=st.floats(0.2, 20.0),
    width=st.floats(0.2, 4.0),
    orientation=st.floats(-math.pi, math.pi),
    u=st.floats(-0.5, 0.5),
    v=st.floats(-0.5, 0.5),
)
def test_the_circles_cover_a_rectangle_and_a_long_one_closely(length, width, orientation, u, v):
    from commonroad.geometry.shape import Rectangle

    from experiments.commonroad_scenario import COVER_ELONGATION, covering_circles

    assume(abs(max(length, width) / min(length, width) - COVER_ELONGATION) > 1e-6)
    circles = covering_circles(Rectangle(length, width, np.array([1.0, -2.0]), orientation), "t")
    c, s = math.cos(orientation), math.sin(orientation)
    # a point of the rectangle, and its corners
    points = [(u * length, v * width)] + [
        (a * length / 2, b * width / 2) for a in (-1, 1) for b in (-1, 1)
    ]
    for p, q in points:
        point = np.array([1.0 + c * p - s * q, -2.0 + s * p + c * q])
        assert min(np.hypot(*(point - centre)) - radius for centre, radius in circles) <= 1e-9
    single = math.hypot(length, width) / 2
    assert all(radius <= single + 1e-9 for _, radius in circles)
    long, short = max(length, width), min(length, width)
    if long >= COVER_ELONGATION * short:
        # no circle reaches farther than (sqrt(2) - 1) / 2 of the width beyond the long sides
        assert len(circles) == math.ceil(long / short - 1e-9)
        assert all(radius <= short / math.sqrt(2) + 1e-9 for _, radius in circles)
    else:
        assert len(circles) == 1


@needs_commonroad
def test_a_shape_without_area_gets_its_enclosing_circle():
    from commonroad.geometry.shape import Polygon

    from experiments.commonroad_scenario import covering_circles

    segment = Polygon(np.array([[0.0, 0.0], [1.0, 0.0], [4.0, 0.0], [0.0, 0.0]]))
    ((centre, radius),) = covering_circles(segment, "t")
    assert centre == pytest.approx([2.0, 0.0]) and radius == pytest.approx(2.0)


def _planning_problem(text: str) -> str:
    return re.search(r"  <planningProblem.*?</planningProblem>\n", text, re.S).group(0)


def _edits():
    """(name, edit of the hand-written file's text, words the error must hold)."""
    start = "<x>5.0000</x>\n          <y>0.2500</y>"
    goal = "<x>112.8562</x>\n            <y>32.4991</y>"
    trajectory = r"    <trajectory>.*?</trajectory>\n"
    occupancy = (
        "    <occupancySet>\n      <occupancy>\n        <shape>\n          <circle>\n"
        "            <radius>1.0</radius>\n          </circle>\n        </shape>\n"
        "        <time>\n          <exact>1</exact>\n        </time>\n      </occupancy>\n"
        "    </occupancySet>\n"
    )
    point = "        <point>\n          <x>1.0</x>\n          <y>1.0</y>\n        </point>\n"
    return [
        (
            "no planning problem",
            lambda t: t.replace(_planning_problem(t), ""),
            "exactly one planning problem (nearlimit drives one car), found 0",
        ),
        (
            "two planning problems",
            lambda t: t.replace(
                _planning_problem(t),
                _planning_problem(t) + _planning_problem(t).replace('id="300"', 'id="301"'),
            ),
            "found 2 (300, 301)",
        ),
        (
            "start off every lanelet",
            lambda t: t.replace(start, start.replace("0.2500", "30.0000")),
            "no route for the planning problem",
        ),
        (
            "start off the centre line",
            lambda t: t.replace(start, start.replace("0.2500", "1.2500")),
            "1.00 m from the route's centre line",
        ),
        (
            "goal behind the start",
            lambda t: t.replace(goal, "<x>2.0000</x>\n            <y>0.2500</y>"),
            "no goal position lies ahead of the start",
        ),
        (
            "no trajectory",
            lambda t: re.sub(trajectory, "", t, flags=re.S),
            "obstacle 200: a dynamic obstacle with no prediction",
        ),
        (
            "set-based prediction",
            lambda t: re.sub(trajectory, occupancy, t, flags=re.S),
            "obstacle 200: a dynamic obstacle with a SetBasedPrediction",
        ),
        (
            "a shape no circle covers",
            lambda t: re.sub(
                r"      <polygon>.*?</polygon>\n",
                "      <polygon>\n" + 3 * point + "      </polygon>\n",
                t,
                flags=re.S,
            ),
            "obstacle 101: its Polygon shape is empty",
        ),
        ("not XML", lambda t: "a text file", "not a readable CommonRoad file"),
        (
            "a start that turns",
            lambda t: t.replace(
                _planning_problem(t),
                _planning_problem(t).replace(
                    "<yawRate>\n        <exact>0.0</exact>", "<yawRate>\n        <exact>0.3</exact>"
                ),
            ),
            "the initial state's yaw_rate is 0.3",
        ),
    ]


@needs_commonroad
@pytest.mark.parametrize(
    ("edit", "words"), [(e, w) for _, e, w in _edits()], ids=[n for n, _, _ in _edits()]
)
def test_a_scenario_that_cannot_be_used_gets_an_error_naming_what_is_missing(tmp_path, edit, words):
    text = edit(HANDWRITTEN.read_text())
    assert text != HANDWRITTEN.read_text()
    path = tmp_path / "bad.xml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as error:
        load_scenario(path)
    assert str(error.value).startswith(str(path)) and words in str(error.value)


@needs_commonroad
def test_an_export_to_a_missing_folder_says_so(tmp_path, capsys):
    target = tmp_path / "no-such-folder" / "out.xml"
    assert main(["scenario", "export", "paper-lap", "--commonroad", str(target)]) == 2
    assert f"{target}: cannot write the CommonRoad file: No such file or directory" in (
        capsys.readouterr().err
    )


@needs_commonroad
def test_a_route_that_needs_a_lane_change_is_refused(tmp_path):
    # A second lane left of the first (bounds y = 4 and 8); the goal on it, the start on lane 1.
    text = HANDWRITTEN.read_text()
    lane = (
        '  <lanelet id="4">\n    <leftBound>\n'
        + "".join(
            f"      <point>\n        <x>{x}</x>\n        <y>8.0</y>\n      </point>\n"
            for x in (0.0, 60.0)
        )
        + "    </leftBound>\n    <rightBound>\n"
        + "".join(
            f"      <point>\n        <x>{x}</x>\n        <y>4.0</y>\n      </point>\n"
            for x in (0.0, 60.0)
        )
        + '    </rightBound>\n    <adjacentRight ref="1" drivingDir="same"/>\n'
        + "    <laneletType>urban</laneletType>\n  </lanelet>\n"
    )
    text = text.replace(
        '    <successor ref="2"/>\n',
        '    <successor ref="2"/>\n    <adjacentLeft ref="4" drivingDir="same"/>\n',
        1,
    )
    text = text.replace('  <lanelet id="2">', lane + '  <lanelet id="2">')
    text = text.replace(
        "<x>112.8562</x>\n            <y>32.4991</y>", "<x>50.0000</x>\n            <y>6.0000</y>"
    )
    path = tmp_path / "lane_change.xml"
    path.write_text(text)
    with pytest.raises(
        ScenarioError, match=r"every route needs a lane change .*nearlimit follows one lane"
    ):
        load_scenario(path)


@needs_commonroad
def test_run_reads_a_commonroad_file_with_the_mu_flag(tmp_path):
    out = tmp_path / "run"
    args = ["run", str(HANDWRITTEN), "--mu", "0.7", "--planner", "qss-tracker", "--time-limit", "1"]
    assert main([*args, "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    scenario = load_scenario(HANDWRITTEN)
    assert summary["scenario"] == "handwritten_2020a"
    assert summary["half_width_m"] == pytest.approx(scenario.half_width)
    # The QSS lap of this path at mu = 0.7, computed here: the file's own default (1) gives another.
    expected = qss_profile(scenario.path, identified_envelope().scaled(0.7), 8.0).lap_time
    assert summary["qss_lap_time_s"] == pytest.approx(expected, rel=1e-9)
    at_mu_1 = qss_profile(scenario.path, identified_envelope().scaled(1.0), 8.0).lap_time
    assert abs(at_mu_1 - expected) > 0.3
