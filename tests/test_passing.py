"""Passing sides chosen together (nearlimit.passing) against brute force and geometry."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from nearlimit.obstacles import CircleObstacle, passing_side, place_obstacle
from nearlimit.passing import FREE_MOVE, MIN_SLOT, chosen_sides, passing_points
from nearlimit.path import ReferencePath, Straight

ROAD = ReferencePath.from_segments([Straight(2000.0)])
ROOM = 5.0 - 0.805 - 0.3  # m: the 5 m road less the corridor's inset for the default car


def placed_row(rows):
    """Static obstacles (s, offset, radius) on the straight, placed with the paper's rule."""
    return tuple(
        place_obstacle(CircleObstacle(s, offset, radius), ROAD) for s, offset, radius in rows
    )


def sides(placed) -> tuple[int, ...]:
    return tuple(p.parabola.side for p in placed)


def row_cost(placed, choice, start_s: float = 0.0) -> float:
    """Sum of (d / g^2)^2 over neighbours, eq. (2) of nearlimit.passing, and FREE_MOVE^2 for
    each side against the rule, written out again."""
    ordered = sorted(zip(placed, choice, strict=True), key=lambda pair: pair[0].s)
    cost, last_s, last_y = 0.0, start_s, 0.0
    for p, side in ordered:
        y = p.lateral_offset + side * p.parabola.vertex_offset
        cost += (abs(y - last_y) / max(p.s - last_s, 1.0) ** 2) ** 2
        cost += FREE_MOVE**2 * (side != p.parabola.side)
        last_s, last_y = p.s, y
    return cost


def test_an_alternating_slalom_is_passed_on_one_side():
    """Offsets alternating by +-0.2 m every 30 m: the paper's rule alternates the sides (a
    swing of 2 eta_v at every obstacle); passing all on one side swings 0.4 m."""
    rows = [(40.0 + 30.0 * i, 0.2 * (-1) ** i, 0.5) for i in range(6)]
    placed = placed_row(rows)
    assert sides(placed) == (-1, 1, -1, 1, -1, 1)
    chosen = chosen_sides(placed, ROOM)
    assert len(set(sides(chosen))) == 1
    points = [passing_points(p)[p.parabola.side] for p in chosen]
    assert np.max(np.abs(np.diff(points))) == pytest.approx(0.4, abs=1e-9)


def test_obstacles_far_apart_keep_the_papers_rule():
    rows = [(50.0 + 800.0 * i, 0.4 * (-1) ** i, 0.8) for i in range(3)]
    placed = placed_row(rows)
    assert sides(chosen_sides(placed, ROOM)) == sides(placed)


def test_a_side_against_the_rule_needs_its_slot_to_the_road_edge():
    """Two obstacles 20 m apart, 0.3 m left and right of the path: on a wide road both are
    passed on one side (a swing of 0.6 m instead of 4.9 m), the second against the rule, at
    2.73 m from the path; when that leaves less than MIN_SLOT to the corridor's edge, the car
    swings."""
    placed = placed_row([(60.0, 0.3, 0.5), (80.0, -0.3, 0.5)])
    assert sides(placed) == (-1, 1)
    outer = abs(passing_points(placed[1])[-1])
    assert outer == pytest.approx(2.73, abs=0.01)
    assert sides(chosen_sides(placed, outer + MIN_SLOT + 0.01)) == (-1, -1)
    assert sides(chosen_sides(placed, outer + MIN_SLOT - 0.01)) == (-1, 1)


def test_the_chosen_parabola_is_the_rule_parabola_mirrored():
    placed = placed_row([(40.0, 0.3, 0.5), (70.0, -0.3, 0.5)])
    chosen = chosen_sides(placed, ROOM)
    for before, after in zip(placed, chosen, strict=True):
        if after.parabola.side != before.parabola.side:
            xi = np.linspace(-3.0, 3.0, 7)
            mirrored = before.parabola.boundary(xi)
            # the mirror image about the path's axis through the obstacle's centre
            cy = before.parabola.centre[1]
            np.testing.assert_allclose(after.parabola.boundary(xi)[:, 1], 2 * cy - mirrored[:, 1])
            np.testing.assert_allclose(after.parabola.boundary(xi)[:, 0], mirrored[:, 0])
        assert after.s == before.s and after.obstacle == before.obstacle


@given(
    st.lists(
        st.tuples(st.floats(20.0, 400.0), st.floats(-1.5, 1.5), st.floats(0.3, 1.5)),
        min_size=1,
        max_size=7,
    )
)
def test_the_dynamic_programme_finds_the_cheapest_row(rows):
    """Against every one of the 2^n side choices with the rule's side or the other when it
    leaves MIN_SLOT to the corridor's edge, each passing point on the road when one can be."""
    placed = placed_row(rows)
    chosen = chosen_sides(placed, ROOM)
    allowed = []
    for p in placed:
        rule, points = p.parabola.side, passing_points(p)
        open_sides = [rule] + [-rule] * (ROOM - abs(points[-rule]) >= MIN_SLOT)
        inside = [side for side in open_sides if abs(points[side]) <= ROOM]
        allowed.append(inside or open_sides)
    best = min(row_cost(placed, choice) for choice in itertools.product(*allowed))
    got = sides(chosen)
    assert all(side in options for side, options in zip(got, allowed, strict=True))
    assert row_cost(placed, got) <= best * (1 + 1e-9) + 1e-8


def test_no_static_obstacles_is_no_choice():
    assert chosen_sides((), ROOM) == ()


def test_a_lone_obstacle_centred_on_a_straight_keeps_the_rule():
    (placed,) = placed_row([(100.0, 0.0, 1.0)])
    assert placed.parabola.side == passing_side(0.0, 0.0)
    assert sides(chosen_sides((placed,), ROOM)) == (placed.parabola.side,)
