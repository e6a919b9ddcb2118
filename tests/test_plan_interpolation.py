"""Positions between a plan's stages (nearlimit.planning.Plan.sample, position_curve) against
the circle the plan's stages lie on, and the chord's closed form."""

import numpy as np
import pytest

from nearlimit.planning import Plan, position_curve

RADIUS, SPEED, STEP = 20.0, 12.5, 0.2  # m, m/s, s


def _circle_plan(stages: int = 16) -> Plan:
    t = np.arange(stages) * STEP
    angle = SPEED * t / RADIUS
    return Plan(
        t=t, xy=np.column_stack([RADIUS * np.sin(angle), RADIUS * (1 - np.cos(angle))]),
        heading=angle, speed=np.full(stages, SPEED), accel=np.arange(stages - 1) * 0.1,
        sigma=SPEED * t, states=np.zeros((stages, 0)), controls=np.zeros((stages - 1, 0)),
        model="path", success=True, status="test",
    )  # fmt: skip


def _radial(xy) -> float:
    return float(np.hypot(xy[0], xy[1] - RADIUS) - RADIUS)


def test_between_stages_the_plan_stays_on_its_circle_where_the_chord_cuts_inside():
    plan = _circle_plan()
    sagitta = (SPEED * STEP) ** 2 / (8 * RADIUS)  # the chord's depth at its middle, 3.9 cm
    for time in np.arange(0.0, plan.t[-1], 0.01):
        assert abs(_radial(plan.sample(time)[0])) < 2e-4
    middle = 0.5 * (plan.xy[3] + plan.xy[4])
    assert _radial(middle) == pytest.approx(-sagitta, rel=0.01)


def test_the_plan_passes_through_its_stages_and_holds_its_ends():
    plan = _circle_plan()
    for time, xy in zip(plan.t, plan.xy, strict=True):
        assert plan.sample(time)[0] == pytest.approx(xy, abs=1e-12)
    assert plan.sample(-1.0)[0] == pytest.approx(plan.xy[0], abs=1e-12)
    assert plan.sample(99.0)[0] == pytest.approx(plan.xy[-1], abs=1e-12)
    _, heading, speed, accel = plan.sample(0.5)
    assert heading == pytest.approx(SPEED * 0.5 / RADIUS) and speed == SPEED
    assert accel == pytest.approx(0.2)  # stage 2's, held over [0.4, 0.6)


def test_a_straight_line_at_varying_speed_is_interpolated_exactly():
    """Positions quadratic in time (constant acceleration) are on the parabolas whose slopes
    the curve takes, so the curve is exact between the stages too."""
    t = np.arange(6) * STEP
    along = 10.0 * t + 0.5 * 3.0 * t**2
    xy = np.column_stack([along * np.cos(0.4), along * np.sin(0.4)])
    for time in np.arange(0.0, t[-1], 0.013):
        expected = 10.0 * time + 1.5 * time**2
        assert position_curve(t, xy)(time) == pytest.approx(
            expected * np.array([np.cos(0.4), np.sin(0.4)]), abs=1e-9
        )


def test_two_points_are_joined_by_their_line():
    t, xy = np.array([0.0, 0.2]), np.array([[0.0, 0.0], [2.0, 1.0]])
    assert position_curve(t, xy)(0.05) == pytest.approx([0.5, 0.25], abs=1e-12)


def test_a_heading_that_crosses_pi_is_sampled_the_short_way():
    """Headings from arctan2 along -x alternate between +pi and -pi (rounding decides the
    sign); between two stages the sampled heading must stay along -x, not turn round to 0."""
    t = np.arange(6) * STEP
    wrapped = np.array([np.pi, -np.pi, np.pi - 0.01, -np.pi + 0.01, -np.pi, np.pi])
    x = -SPEED * t
    plan = Plan(
        t=t, xy=np.column_stack([x, np.zeros_like(x)]), heading=wrapped,
        speed=np.full(6, SPEED), accel=np.zeros(5), sigma=SPEED * t, states=np.zeros((6, 0)),
        controls=np.zeros((5, 0)), model="path", success=True, status="test",
    )  # fmt: skip
    for time in np.arange(0.0, t[-1], 0.01):
        heading = plan.sample(time)[1]
        assert np.cos(heading) == pytest.approx(-1.0, abs=1e-3)
    assert np.max(np.abs(np.diff(plan.heading))) <= 0.02 + 1e-12
