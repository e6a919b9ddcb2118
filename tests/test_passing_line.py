"""The passing line (nearlimit.passing_line; docs/design.md pitfall 49): edge distances
against the parabola's closed form and a scan along the line, the offsets by hand."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from nearlimit.obstacles import bounding_parabola, moved
from nearlimit.passing_line import EDGE_ROOM, PASSING_MARGIN, edge_distance, passing_offsets

LEFT = bounding_parabola((40.0, 0.3), 0.8, 0.0, +1)  # on a straight along +X
RIGHT = bounding_parabola((70.0, -0.2), 0.6, 0.0, -1)


@given(
    x=st.floats(0.0, 80.0),
    y=st.floats(-1.0, 4.0),
    side=st.sampled_from([1, -1]),
)
def test_along_the_axis_normal_the_edge_is_the_closed_form(x, y, side):
    """With the normal along the parabola's own eta axis, p = eta_v - side eta - a xi^2 is
    linear in eta: the edge is side (eta_v - a xi^2) from the centre, so the distance from
    eta_r is eta_v - a xi^2 - side eta_r where that is positive."""
    parabola = bounding_parabola((40.0, 0.3), 0.8, 0.0, side)
    xi, eta = x - 40.0, y - 0.3
    expected = max(parabola.vertex_offset - parabola.width_coefficient * xi**2 - side * eta, 0.0)
    distance = edge_distance(
        np.array(parabola.coefficients)[None, None],
        np.array([[x, y]]),
        np.array([[0.0, 1.0]]),
        np.array([float(side)]),
    )
    assert distance[0, 0] == pytest.approx(expected, abs=1e-9)


@given(
    heading=st.floats(-np.pi, np.pi),
    turn=st.floats(-0.6, 0.6),
    along=st.floats(-15.0, 15.0),
    across=st.floats(-1.0, 1.0),
    side=st.sampled_from([1, -1]),
)
def test_the_edge_distance_is_where_a_scan_along_the_line_first_leaves(
    heading, turn, along, across, side
):
    """A parabola turned ``turn`` rad from the line's tangent: the distance is the first t
    at which p(r + t side n) <= 0, found by scanning t every 0.1 mm."""
    centre = np.array([5.0, -3.0])
    parabola = moved(bounding_parabola((0.0, 0.0), 0.9, 0.0, side), centre, heading + turn)
    tangent = np.array([np.cos(heading), np.sin(heading)])
    normal = np.array([-tangent[1], tangent[0]])
    point = centre + along * tangent + across * normal
    distance = edge_distance(
        np.array(parabola.coefficients)[None, None], point[None], normal[None], np.array([side])
    )[0, 0]
    t = np.arange(0.0, 30.0, 1e-4)
    line = point + np.outer(t, side * normal)
    free = parabola(line[:, 0], line[:, 1]) <= 0.0
    assert free.any()  # the line leaves the parabola within 30 m
    assert distance == pytest.approx(t[np.argmax(free)], abs=2e-4)


def _offsets(parabolas, sides, xs, mask=None, half=5.0):
    coefficients = np.array([[p.coefficients for p in parabolas]] * len(xs))
    points = np.column_stack([xs, np.zeros(len(xs))])
    normals = np.tile([0.0, 1.0], (len(xs), 1))
    mask = np.ones((len(xs), len(parabolas))) if mask is None else mask
    lower, upper = np.full(len(xs), -half), np.full(len(xs), half)
    return passing_offsets(coefficients, mask, np.array(sides), points, normals, lower, upper)


def _closed_form_edge(parabola, x):
    """How far a point on the path (y = 0) at ``x`` is inside ``parabola`` (axis along +X)
    along its passing side: eta_v - a xi^2 - side eta (0 where free)."""
    xi, eta = x - parabola.centre[0], -parabola.centre[1]
    inside = parabola.vertex_offset - parabola.width_coefficient * xi**2 - parabola.side * eta
    return np.maximum(inside, 0.0)


def test_offsets_follow_the_edge_on_the_passing_side_and_vanish_away_from_it():
    """Along the path past a left and a right obstacle the reference moves to each edge plus
    the margin on its side (the parabola's closed form), and stays on the path where neither
    covers it."""
    xs = np.linspace(0.0, 120.0, 241)
    offsets = _offsets([LEFT, RIGHT], [1, -1], xs)
    left, right = _closed_form_edge(LEFT, xs), _closed_form_edge(RIGHT, xs)
    assert not np.any((left > 0) & (right > 0))  # the two never cover one point here
    expected = np.where(left > 0, left + PASSING_MARGIN, 0.0)
    expected -= np.where(right > 0, right + PASSING_MARGIN, 0.0)
    np.testing.assert_allclose(offsets, expected, atol=1e-9)
    assert offsets[80] > 3.0 and offsets[140] < -2.5 and offsets[0] == offsets[-1] == 0.0


def test_offsets_are_zero_unseen_or_between_two_sides_and_clipped_to_the_corridor():
    """A stage that does not see the obstacle, or sees obstacles wanting both sides, stays on
    the path; an edge beyond the corridor is cut EDGE_ROOM inside the corridor's bound."""
    xs = np.array([40.0])
    assert _offsets([LEFT], [1], xs, mask=np.zeros((1, 1)))[0] == 0.0
    both = moved(RIGHT, (40.0, 0.0), 0.0)
    assert _offsets([LEFT, both], [1, -1], xs)[0] == 0.0
    assert _offsets([LEFT], [1], xs, half=2.5)[0] == pytest.approx(2.5 - EDGE_ROOM)
    beside_right = np.array([70.0])
    assert _offsets([RIGHT], [-1], beside_right, half=2.5)[0] == pytest.approx(EDGE_ROOM - 2.5)
    assert _offsets([LEFT], [1], xs, half=0.3)[0] == 0.0  # never across the path


def _random_moving_50(passing_line: bool):
    from dataclasses import replace

    from experiments.comparison import run_planner
    from experiments.random_scenario import random_scenario
    from experiments.scenario import parse_scenario
    from experiments.setup import Setup
    from nearlimit.horizon import HorizonConfig

    scenario = parse_scenario(random_scenario(50, moving=True), "random-moving:50", "seed 50")
    setup = Setup(horizon=HorizonConfig(passing_line=passing_line))
    return run_planner(replace(scenario, mu=0.7), "nlp", time_limit=25.0, setup=setup)[1]


def test_the_passing_line_takes_the_car_past_where_it_stalled():
    """random-moving:50 at mu 0.7 (issue 14's sweep): without the passing line nlp comes to
    a stop about 101 m along the path and the stall check ends the run at 15.7 s (scp and the
    bicycle as well); with it the car drives on, clear of every obstacle."""
    without = _random_moving_50(passing_line=False)
    assert without.end_reason == "stalled" and without.distance_m < 110.0
    with_line = _random_moving_50(passing_line=True)
    assert with_line.end_reason == "time_limit" and with_line.distance_m > 200.0
    assert with_line.collisions == 0 and with_line.min_obstacle_clearance_m > 0.0


def test_nlp_and_scp_plans_agree_on_the_passing_line():
    """Closing on an obstacle moving along a straight, the real-time nlp and scp (two
    implementations of eq. (13), CasADi and CVXPY) reach the same cost with the passing line
    (624 and 624 measured) and both pass beyond the parabola's edge; the passing line lowers
    the cost of the same request from about 940."""
    from dataclasses import replace

    from nearlimit.envelope import identified_envelope
    from nearlimit.horizon import prepare_request
    from nearlimit.obstacles import CircleObstacle, place_obstacle
    from nearlimit.path import ReferencePath, Straight
    from planner_convex import ScpPlanner
    from planner_nlp import NlpPlanner

    envelope = identified_envelope()
    straight = ReferencePath.from_segments([Straight(400.0)])
    mover = place_obstacle(CircleObstacle(25.0, 0.0, 0.8, vx=5.0), straight)
    state = [10.0, 0.0, 0.0, 8.0, 0.0, 0.0]
    request = prepare_request(state, straight, envelope, 1.0, obstacles=(mover,), s_hint=10.0)
    costs = {}
    for name, planner in (
        ("nlp", NlpPlanner(mode="realtime", gamma=envelope.gamma)),
        ("scp", ScpPlanner(gamma=envelope.gamma)),
    ):
        for line in (True, False):
            planner.reset()
            for _ in range(3):  # warm-started, as in closed loop
                plan = planner.plan(replace(request, passing_line=line))
            assert plan.success
            costs[name, line] = plan.cost
            beside = np.argmin(np.abs(plan.xy[:, 0] - (25.0 + 5.0 * (plan.t - plan.t[0]))))
            assert abs(plan.xy[beside, 1]) > mover.parabola.vertex_offset - 0.1
    assert costs["nlp", True] == pytest.approx(costs["scp", True], rel=0.01)
    assert costs["nlp", True] < 0.8 * costs["nlp", False]
    assert costs["scp", True] < 0.8 * costs["scp", False]
