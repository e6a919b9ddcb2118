"""A plan's own acceleration, from its positions: closed forms on a circle and a straight."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from nearlimit.envelope import identified_envelope
from nearlimit.plan_acceleration import (
    GRIP_EXCESS,
    beyond_grip,
    envelope_reach,
    planned_acceleration,
)
from nearlimit.planning import Plan

STEP = 0.2  # s, the planners' stage step
ENV = identified_envelope()


def _plan(xy: np.ndarray) -> Plan:
    n = len(xy)
    return Plan(
        t=STEP * np.arange(n),
        xy=xy,
        heading=np.zeros(n),
        speed=np.zeros(n),
        accel=np.zeros(max(n - 1, 0)),
        sigma=np.zeros(n),
        states=np.zeros((n, 0)),
        controls=np.zeros((max(n - 1, 0), 0)),
        model="path",
        success=True,
        status="test",
    )


@given(speed=st.floats(2.0, 40.0), radius=st.floats(8.0, 200.0))
def test_a_circle_at_constant_speed_accelerates_as_its_chords_say(speed, radius):
    """Positions on a circle every STEP s: the second difference's magnitude is exactly
    2 R (1 - cos(theta)) / h^2 with theta = v h / R (v^2 / R as h -> 0)."""
    angle = speed * STEP / radius * np.arange(16)
    xy = radius * np.column_stack([np.cos(angle), np.sin(angle)])
    expected = 2 * radius * (1 - np.cos(speed * STEP / radius)) / STEP**2
    assert planned_acceleration(_plan(xy)) == pytest.approx(np.full(14, expected), rel=1e-9)
    assert expected == pytest.approx(speed**2 / radius, rel=0.02 + (speed * STEP / radius) ** 2)


def test_constant_braking_on_a_straight_is_its_deceleration():
    t = STEP * np.arange(16)
    x = 20.0 * t - 0.5 * 3.0 * t**2
    plan = _plan(np.column_stack([x, np.full_like(x, 2.0)]))
    assert planned_acceleration(plan) == pytest.approx(np.full(14, 3.0), rel=1e-9)


def test_beyond_grip_is_judged_against_the_envelope_at_the_roads_friction():
    """A 20 m circle at the speed that asks 1.05x and 1.15x the envelope's reach (on its
    chords): within at mu = 1, and beyond at 1.15x; on a wet road (mu 0.5) both are beyond."""
    reach = envelope_reach(ENV)
    radius = 20.0
    for share, beyond in ((1.05, False), (1.15, True)):
        # the chord's acceleration 2 R (1 - cos theta) / h^2 equal to share * reach
        theta = np.arccos(1 - share * reach * STEP**2 / (2 * radius))
        angle = theta * np.arange(16)
        plan = _plan(radius * np.column_stack([np.cos(angle), np.sin(angle)]))
        assert planned_acceleration(plan).max() == pytest.approx(share * reach, rel=1e-9)
        assert beyond_grip(planned_acceleration(plan), ENV) is beyond
        assert beyond_grip(planned_acceleration(plan), ENV.scaled(0.5)) is True
    assert pytest.approx(1.1) == GRIP_EXCESS


def test_a_plan_of_two_stages_has_no_interior_acceleration():
    assert planned_acceleration(_plan(np.zeros((2, 2)))).size == 0
    assert beyond_grip(planned_acceleration(_plan(np.zeros((2, 2)))), ENV) is False
