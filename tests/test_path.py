"""Reference path geometry against closed forms."""

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from nearlimit.path import (
    PAPER_SEGMENTS,
    Arc,
    BezierTurn,
    PathError,
    ReferencePath,
    Straight,
    paper_path,
)

segments = st.one_of(
    st.builds(Straight, st.floats(5.0, 80.0)),
    st.builds(Arc, st.floats(10.0, 200.0), st.floats(0.3, 3.0) | st.floats(-3.0, -0.3)),
    st.builds(BezierTurn, st.floats(0.3, 2.5) | st.floats(-2.5, -0.3), st.floats(15.0, 60.0)),
)
chains = st.lists(segments, min_size=1, max_size=5)


@given(radius=st.floats(5.0, 300.0), angle=st.floats(0.1, 6.0), left=st.booleans())
def test_arc_length_is_radius_times_angle_and_curvature_one_over_radius(radius, angle, left):
    signed = angle if left else -angle
    path = ReferencePath.from_segments([Arc(radius, signed)])
    assert path.length == pytest.approx(radius * angle, rel=1e-9)
    assert np.allclose(path.curvature, np.sign(signed) / radius)
    assert path.heading_at(path.length) == pytest.approx(signed, abs=1e-9)
    # Every sample lies on the circle.
    centre = np.array([0.0, radius * np.sign(signed)])
    assert np.allclose(np.hypot(*(path.xy - centre).T), radius, atol=1e-9)


def test_straight_has_zero_curvature_and_exact_length():
    path = ReferencePath.from_segments([Straight(42.0)], start_xy=(1.0, 2.0), start_heading=0.3)
    assert path.length == pytest.approx(42.0)
    assert np.all(path.curvature == 0)
    assert np.allclose(path.position(42.0), [1 + 42 * np.cos(0.3), 2 + 42 * np.sin(0.3)])


@given(chain=chains)
def test_joins_are_g1_continuous(chain):
    path = ReferencePath.from_segments(chain)
    steps = np.hypot(*np.diff(path.xy, axis=0).T)
    assert np.all(steps <= 0.05 * 1.02)  # no jump in position
    ds = np.diff(path.s)
    assert np.allclose(steps, ds, rtol=2e-3, atol=1e-6)  # s is arc length
    # Heading changes by at most |kappa| ds between samples: no kink at a join.
    assert np.all(
        np.abs(np.diff(path.heading)) <= np.abs(path.curvature[1:]).max() * 0.05 * 1.2 + 1e-9
    )
    total_turn = sum(s.angle for s in chain if not isinstance(s, Straight))
    assert path.heading[-1] - path.heading[0] == pytest.approx(total_turn, abs=1e-3)


@given(chain=chains, fraction=st.floats(0.05, 0.95), offset_share=st.floats(-0.4, 0.4))
def test_closest_point_of_offset_point_is_back_at_s(chain, fraction, offset_share):
    path = ReferencePath.from_segments(chain)
    radius_min = 1.0 / max(np.abs(path.curvature).max(), 1e-3)
    s = fraction * path.length
    offset = offset_share * min(radius_min, 10.0)
    assume(s > abs(offset) + 0.5 and path.length - s > abs(offset) + 0.5)
    point = path.offset_point(s, offset)
    s_found, lateral = path.project(point, s_hint=s + 3.0)
    assert s_found == pytest.approx(s, abs=2e-3)
    assert lateral == pytest.approx(offset, abs=2e-3)


def test_hint_keeps_the_search_on_the_right_branch():
    # A hairpin: the return leg runs 2 m beside the outbound leg.
    path = ReferencePath.from_segments([Straight(50.0), Arc(1.0, np.pi), Straight(50.0)])
    outbound_point = np.array([30.0, 0.6])  # 0.6 m left of the outbound leg, 1.4 m from the return
    s_global, _ = path.project(outbound_point)
    s_return, e_return = path.project(outbound_point, s_hint=path.length - 20.0, window=15.0)
    assert s_global == pytest.approx(30.0, abs=1e-6)
    assert s_return > 55.0 and e_return == pytest.approx(1.4, abs=1e-6)  # left of the return leg


def test_lateral_error_is_positive_on_the_left():
    path = ReferencePath.from_segments([Straight(20.0)])
    assert path.project([5.0, 1.5])[1] == pytest.approx(1.5)
    assert path.project([5.0, -0.5])[1] == pytest.approx(-0.5)


def test_paper_path_matches_the_paper():
    path = paper_path()
    bezier = ReferencePath.from_segments([PAPER_SEGMENTS[3]]).length
    assert path.length == pytest.approx(
        60 + 20 * np.pi + 200 + bezier + 100 + 10 * np.pi + bezier, rel=1e-9
    )
    assert path.heading[-1] == pytest.approx(2 * np.pi, abs=1e-9)
    assert np.abs(path.curvature).max() == pytest.approx(0.1)
    assert path.curvature_at(100.0) == pytest.approx(1 / 20)
    assert path.curvature_at(490.0) == pytest.approx(1 / 10)


def test_path_from_points_recovers_a_circle():
    theta = np.linspace(0, np.pi, 400)
    points = np.column_stack([30 * np.sin(theta), 30 - 30 * np.cos(theta)])
    path = ReferencePath.from_points(points)
    assert path.length == pytest.approx(30 * np.pi, rel=1e-3)
    assert np.median(path.curvature) == pytest.approx(1 / 30, rel=0.02)


@pytest.mark.parametrize(
    ("points", "fragment"),
    [
        ([[0, 0], [1, 0], [2, 0]], "at least 4 points"),
        ([[0, 0], [1, 0], [1, 0], [2, 0], [3, 0]], "repeats point"),
        ([[0, 0], [1, 0], [2, 0], [1, 0.01], [0, 0.02]], "folds back"),
        ([[0, 0], [1, np.nan], [2, 0], [3, 0]], "finite"),
    ],
)
def test_bad_points_are_named(points, fragment):
    with pytest.raises(PathError, match=fragment):
        ReferencePath.from_points(points)


@pytest.mark.parametrize(
    ("segment", "fragment"),
    [
        (Straight(-1.0), "length must be > 0"),
        (Arc(-5.0, 1.0), "radius must be > 0"),
        (Arc(5.0, 0.0), "non-zero"),
        (BezierTurn(np.pi, 10.0), "below 180 deg"),
    ],
)
def test_bad_segments_are_named(segment, fragment):
    with pytest.raises(PathError, match=f"segment 2: .*{fragment}"):
        ReferencePath.from_segments([Straight(10.0), segment])


# A zig-zagging MPC plan (with the plan curve's straight lead-in and lead-out) on which
# FITPACK's smoothing spline came back 44 500 km long without an error, and the closed loop
# then tried to sample it every 0.1 m.
ZIGZAG = [[0.0, 0.0], [0.876, -0.892], [1.751, -1.784], [2.627, -2.677], [3.502, -3.569], [4.696, -4.786], [5.878, -6.037], [7.122, -7.088], [8.301, -8.409], [9.549, -9.437], [10.84, -10.369], [12.158, -11.489], [13.524, -12.278], [14.902, -13.317], [16.404, -14.145], [17.879, -15.235], [19.388, -16.019], [20.904, -17.069], [22.388, -17.809], [23.994, -18.176], [25.213, -18.454], [26.431, -18.733], [27.65, -19.011], [28.868, -19.29]]  # fmt: skip


def test_a_degenerate_smoothing_spline_falls_back_to_the_interpolating_one():
    points = np.array(ZIGZAG)
    chord = np.sum(np.hypot(*np.diff(points, axis=0).T))
    path = ReferencePath.from_points(points, spacing=0.1)
    assert chord <= path.length <= 1.01 * chord
    _, offset = path.project(points)
    assert np.max(np.abs(offset)) < 1e-3  # it interpolates the points


def test_extended_offset_point_continues_straight_past_both_ends():
    """A quarter circle of R = 10 from the origin heading +x: past its end the path goes on
    straight along +y from (10, 10); before its start along -x; offsets to the left."""
    path = ReferencePath.from_segments([Arc(10.0, np.pi / 2)])
    end = path.length
    np.testing.assert_allclose(path.extended_offset_point(end + 5.0), [10.0, 15.0], atol=1e-3)
    np.testing.assert_allclose(path.extended_offset_point(end + 5.0, 1.0), [9.0, 15.0], atol=1e-3)
    np.testing.assert_allclose(path.extended_offset_point(-4.0, -2.0), [-4.0, -2.0], atol=1e-3)
    inside = np.array([2.0, 7.5])
    np.testing.assert_allclose(
        path.extended_offset_point(inside, 0.5), path.offset_point(inside, [0.5, 0.5]), atol=1e-12
    )
