"""Braking while turning: the envelope's braking rows against the car's g-g-v diagram, and
the polygon's room along u_x against a search on the planners' own constraints."""

from dataclasses import replace

import numpy as np
import pytest
from envelope_margins import radius_by_margins
from hypothesis import given
from hypothesis import strategies as st

from identification.braking import DIRECTIONS, LOWEST_SPEED, fit_braking_rows
from limit.ggv import GGVDiagram, shipped_ggv
from nearlimit.envelope import identified_envelope, paper_envelope

BRAKING = np.cos(DIRECTIONS) < 0


@pytest.mark.parametrize("speed", [10.0, 11.7, 15.0, 20.0, 23.3, 30.0, 37.1, 40.0])
def test_shipped_envelope_brakes_inside_the_cars_ggv(speed):
    """At grid speeds and between them, every braking direction: the planners' constraints
    allow no more than the plant's quasi-steady states hold (0.3 % for the diagram's
    interpolation between speeds). Without the braking rows the same envelope allows 1.2-1.3
    times the car along 150 deg: the check has power."""
    ggv, envelope = shipped_ggv(), identified_envelope()
    directions = DIRECTIONS[BRAKING]
    car = ggv.radius_along(speed, directions)
    assert np.max(radius_by_margins(envelope, speed, directions) / car) <= 1.003
    paper_rows = replace(
        envelope, polygon_a=envelope.polygon_a[:2], polygon_b=envelope.polygon_b[:2]
    )
    at_150 = np.radians([150.0, -150.0])
    ratio = radius_by_margins(paper_rows, speed, at_150) / ggv.radius_along(speed, at_150)
    assert np.all(ratio > 1.15)


def _circle_ggv(braking_radius: float, drive_radius: float) -> GGVDiagram:
    """A synthetic diagram: radius ``drive_radius`` where a_t >= 0, ``braking_radius`` behind."""
    directions = np.linspace(-np.pi, np.pi, 73)[:-1]
    radii = np.where(np.cos(directions) < 0, braking_radius, drive_radius)
    return GGVDiagram(
        speeds=(5.0, 20.0, 45.0),
        directions=tuple(directions),
        radii=tuple(tuple(radii) for _ in range(3)),
    )


@pytest.mark.parametrize("braking_radius", [6.0, 7.5, 8.5])
def test_fitted_rows_are_inside_and_as_large_as_inside_allows(braking_radius):
    """On a diagram of known shape: inside in every braking direction at every speed, and
    the right-hand side 1 % larger leaves it (the rows are the largest that fit)."""
    ggv = _circle_ggv(braking_radius, 12.0)
    fitted = fit_braking_rows(paper_envelope(), ggv, top_speed=40.0)
    assert len(fitted.polygon_b) == 4
    directions = DIRECTIONS[BRAKING]
    for speed in (LOWEST_SPEED, 20.0, 40.0):
        car = ggv.radius_along(speed, directions)
        assert np.max(radius_by_margins(fitted, speed, directions) / car) <= 1 + 1e-6
    slope = -fitted.polygon_a[2][0]
    looser = replace(
        fitted, polygon_b=(*fitted.polygon_b[:2], *(1.01 * np.array(fitted.polygon_b[2:])))
    )
    assert slope > 0
    car = ggv.radius_along(20.0, directions)
    assert np.max(radius_by_margins(looser, 20.0, directions) / car) > 1.001


def test_an_envelope_inside_already_is_left_as_it_is():
    envelope = paper_envelope()
    kept = fit_braking_rows(envelope, _circle_ggv(12.0, 12.0), top_speed=40.0)
    assert kept == envelope and kept.metadata["braking_rows"] == {"added": False}
    assert "braking_rows" not in envelope.metadata  # the caller's envelope is not touched


def test_a_diagram_at_another_friction_is_refused():
    ggv = _circle_ggv(7.0, 12.0)
    with pytest.raises(ValueError, match="mu"):
        fit_braking_rows(paper_envelope().scaled(0.7), ggv, top_speed=40.0)


@given(lateral=st.floats(0.0, 8.0))
def test_polygon_room_matches_a_search_on_the_margins(lateral):
    """The QSS passes' room along u_x (:meth:`tangential_room_lines`) is the largest u_x (and
    braking) the polygon's own margins admit at u_y = +-lateral."""
    envelope = identified_envelope()
    drive_lines, brake_lines = envelope.tangential_room_lines()
    polygon = slice(1, 1 + len(envelope.polygon_b))
    for sign, lines in ((1.0, drive_lines), (-1.0, brake_lines)):
        room = min(at_zero - slope * lateral for at_zero, slope in lines)
        lo, hi = 0.0, 50.0
        for _ in range(60):
            mid = (lo + hi) / 2
            controls = np.array([[sign * mid, lateral], [sign * mid, -lateral]])
            inside = np.all(envelope.margins(controls, 20.0)[:, polygon] >= 0)
            lo, hi = (mid, hi) if inside else (lo, mid)
        assert max(room, 0.0) == pytest.approx(lo, abs=1e-9)


@given(
    speed=st.floats(5.0, 40.0),
    directions=st.lists(st.floats(-np.pi, np.pi), min_size=1, max_size=20),
)
def test_envelope_radius_matches_a_search_on_its_margins(speed, directions):
    """AccelerationEnvelope.radius_along (closed form over its constraints) against the
    bisection on the margins, for the shipped envelope with its four rows and the paper's."""
    for envelope in (identified_envelope(), paper_envelope()):
        expected = radius_by_margins(envelope, speed, directions)
        assert envelope.radius_along(speed, np.array(directions)) == pytest.approx(
            expected, abs=1e-9
        )
