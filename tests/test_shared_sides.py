"""Obstacles side by side along the path are passed on one side (nearlimit.shared_sides)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from nearlimit.car import CarGeometry
from nearlimit.corridor import corridor_inset
from nearlimit.obstacles import CircleObstacle, ParabolaMargins, bounding_parabola, place_obstacle
from nearlimit.path import ReferencePath, Straight
from nearlimit.shared_sides import MIN_SLOT, shared_sides

PATH = ReferencePath.from_segments([Straight(300.0)])  # along +x: s = x, offset = y
TIMES = np.linspace(0.0, 3.0, 16)
MARGINS = ParabolaMargins()
INSET = corridor_inset(CarGeometry().half_width)
ANYWHERE = np.column_stack([np.zeros(16), np.full(16, 1e3)])  # the car may be anywhere


def _placed(*obstacles):
    return [place_obstacle(o, PATH) for o in obstacles]


def test_two_obstacles_side_by_side_share_the_side_nearer_the_car():
    left, right = _placed(CircleObstacle(50.0, 0.4, 0.8), CircleObstacle(51.0, -0.6, 0.6))
    assert (left.parabola.side, right.parabola.side) == (-1, 1)  # each on its own: between
    for car_lateral, side in ((1.0, 1), (-1.0, -1)):
        out = shared_sides([left, right], 0.0, 0.0, TIMES, ANYWHERE, car_lateral, 5.0 - INSET)
        assert [o.parabola.side for o in out] == [side, side]
        # the flipped one is the bounding parabola built for that side (the paper's Fig. 5)
        flipped = out[1] if side == -1 else out[0]
        own = right if side == -1 else left
        built = bounding_parabola(own.parabola.centre, own.obstacle.radius, 0.0, side, MARGINS)
        assert flipped.parabola.coefficients == pytest.approx(built.coefficients, abs=1e-12)


def test_obstacles_far_apart_keep_their_own_sides():
    placed = _placed(CircleObstacle(50.0, 0.4, 0.8), CircleObstacle(80.0, -0.6, 0.6))
    out = shared_sides(placed, 0.0, 0.0, TIMES, ANYWHERE, 0.0, 5.0 - INSET)
    assert out == placed


def test_a_slot_wide_enough_between_them_is_left_open():
    placed = _placed(CircleObstacle(50.0, 4.0, 0.5), CircleObstacle(50.0, -4.0, 0.5))
    # vertices 2.43 m from each centre: the slot between them is 8 - 2 x 2.43 = 3.13 m wide
    assert placed[0].parabola.vertex_offset == pytest.approx(2.4328, abs=1e-4)
    assert shared_sides(placed, 0.0, 0.0, TIMES, ANYWHERE, 0.0, 10.0 - INSET) == placed


def test_a_mover_that_meets_a_static_obstacle_within_the_horizon_shares_its_side():
    """Oncoming at 10 m/s from 25 m past a static obstacle: they meet after 2.5 s."""
    static, mover = _placed(
        CircleObstacle(50.0, 0.4, 0.8), CircleObstacle(75.0, -0.6, 0.6, vx=-10.0)
    )
    out = shared_sides([static, mover], 0.0, 0.0, TIMES, ANYWHERE, 2.0, 5.0 - INSET)
    assert [o.parabola.side for o in out] == [1, 1]
    # seen over only the first 1.5 s they are still 10 m apart: no conflict
    assert shared_sides([static, mover], 0.0, 0.0, TIMES[:8], ANYWHERE[:8], 2.0, 5.0 - INSET) == [
        static,
        mover,
    ]


def test_the_side_with_room_wins_when_the_nearer_one_has_none():
    """On a 4.2 m half-width road the left side leaves no corridor; the car is nearer it."""
    placed = _placed(CircleObstacle(50.0, 0.8, 0.8), CircleObstacle(50.5, -0.3, 0.4))
    out = shared_sides(placed, 0.0, 0.0, TIMES, ANYWHERE, 1.0, 4.2 - INSET)
    left_edge = 0.8 + placed[0].parabola.vertex_offset
    right_edge = -0.3 - placed[1].parabola.vertex_offset
    assert 4.2 - INSET - left_edge < 0 <= 4.2 - INSET + right_edge  # only the right has room
    assert [o.parabola.side for o in out] == [-1, -1]


@given(
    offsets=st.lists(st.floats(-1.0, 1.0), min_size=2, max_size=5),
    gaps=st.lists(st.floats(0.0, 8.0), min_size=5, max_size=5),
    car_lateral=st.floats(-3.0, 3.0),
)
def test_no_two_overlapping_obstacles_ask_the_car_between_them(offsets, gaps, car_lateral):
    """Whatever the row, after shared_sides every pair whose grown shapes overlap along the
    path is passed on one side, or the car between them through an open slot."""
    xs = 50.0 + np.cumsum(gaps[: len(offsets)])
    placed = _placed(*(CircleObstacle(float(x), y, 0.6) for x, y in zip(xs, offsets, strict=True)))
    out = shared_sides(placed, 0.0, 0.0, TIMES, ANYWHERE, car_lateral, 5.0 - INSET)
    for a in out:
        for b in out:
            if a is b or a.lateral_offset < b.lateral_offset:
                continue
            overlap = abs(a.s - b.s) < a.parabola.half_length + b.parabola.half_length
            slot = (a.lateral_offset - a.parabola.vertex_offset) - (
                b.lateral_offset + b.parabola.vertex_offset
            )
            between = a.parabola.side == -1 and b.parabola.side == 1 and slot > MIN_SLOT
            apart = a.parabola.side != b.parabola.side
            assert not (overlap and apart and not between), (a.s, b.s, a.lateral_offset)


def test_without_obstacles_nothing_changes():
    assert shared_sides([], 0.0, 0.0, TIMES, ANYWHERE) == []
    one = _placed(CircleObstacle(50.0, 0.4, 0.8))
    assert shared_sides(one, 0.0, 0.0, TIMES, ANYWHERE) == one


def test_a_conflict_the_car_cannot_reach_in_time_is_left_alone():
    """A mover leaving a static obstacle behind overlaps it for the first second only; a car
    84 m away at 27 m/s is not near them then, so each keeps its own side."""
    static, mover = _placed(CircleObstacle(84.0, 0.3, 1.2), CircleObstacle(87.0, -0.8, 0.9, vx=6.2))
    speed = 27.0
    car = np.column_stack([speed * TIMES - 4.5 * TIMES**2, speed * TIMES + 1.0 * TIMES**2])
    assert shared_sides([static, mover], 0.0, 0.0, TIMES, car, 1.0, 5.0 - INSET) == [static, mover]
    out = shared_sides([static, mover], 0.0, 0.0, TIMES, ANYWHERE, 1.0, 5.0 - INSET)
    assert [o.parabola.side for o in out] == [1, 1]
