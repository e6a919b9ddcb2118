"""The plan check and the safety guard (nearlimit.plan_check, nearlimit.guard)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from nearlimit.car import CarGeometry
from nearlimit.envelope import identified_envelope
from nearlimit.guard import SafetyGuard
from nearlimit.horizon import prepare_request
from nearlimit.obstacles import CircleObstacle, PathMotion, place_obstacle
from nearlimit.path import ReferencePath, Straight
from nearlimit.plan_check import check_plan
from nearlimit.planning import Plan

CAR = CarGeometry()
ROAD = ReferencePath.from_segments([Straight(200.0)])
ENV = identified_envelope()


def straight_plan(lateral: float, speed: float = 10.0, t0: float = 0.0, steps: int = 15) -> Plan:
    """A plan along y = lateral at constant speed from x = 0, stages 0.2 s apart."""
    t = t0 + 0.2 * np.arange(steps + 1)
    x = speed * (t - t0)
    return Plan(
        t=t,
        xy=np.column_stack([x, np.full_like(x, lateral)]),
        heading=np.zeros_like(t),
        speed=np.full_like(t, speed),
        accel=np.zeros(steps),
        sigma=x,
        states=np.zeros((steps + 1, 0)),
        controls=np.zeros((steps, 0)),
        model="path",
        success=True,
        status="test",
    )


def test_road_edge_is_the_corner_offset_in_closed_form():
    # On a straight with the car parallel to it, the farthest corner is |y| + half_width.
    for lateral in (0.0, 2.0, -3.5):
        result = check_plan(straight_plan(lateral), ROAD, 5.0, (), CAR)
        assert result.max_footprint_offset_m == pytest.approx(
            abs(lateral) + CAR.half_width, abs=1e-9
        )
    assert check_plan(straight_plan(4.0), ROAD, 5.0, (), CAR).safe  # 4.805 m <= 5 m
    off = check_plan(straight_plan(4.3), ROAD, 5.0, (), CAR)  # 5.105 m > 5 m
    assert not off.safe and "off the road" in off.reason


def test_a_plan_that_starts_inside_the_margin_may_stay_but_not_go_farther():
    # The corner starts 4.9 m out (half width 5, margin 0.25: 0.15 m inside the margin).
    along_the_edge = straight_plan(4.9 - CAR.half_width)
    assert check_plan(along_the_edge, ROAD, 5.0, (), CAR, margin=0.25).safe
    drift = np.column_stack([np.zeros(16), np.linspace(0.0, 0.05, 16)])  # 5 cm to the left
    outward = replace(along_the_edge, xy=along_the_edge.xy + drift)
    verdict = check_plan(outward, ROAD, 5.0, (), CAR, margin=0.25)
    assert not verdict.safe and "kept within 4.90 m" in verdict.reason
    # Near an obstacle: a car standing 0.1 m from a circle may pull away, not come closer.
    standing = replace(straight_plan(0.0, speed=0.0), speed=np.zeros(16))
    beside = CircleObstacle(0.0, CAR.half_width + 0.1 + 1.0, 1.0)
    assert check_plan(standing, ROAD, 5.0, (beside,), CAR, margin=0.25).safe
    closer = replace(standing, xy=standing.xy + drift)
    assert not check_plan(closer, ROAD, 5.0, (beside,), CAR, margin=0.25).safe
    assert check_plan(closer, ROAD, 5.0, (beside,), CAR, margin=0.0).safe  # no contact


def test_obstacle_clearance_is_the_gap_between_body_and_circle_in_closed_form():
    # A circle of radius 1 centred 3 m to the side of the line the car drives along: the
    # gap is 3 - 1 - half_width when the car passes abreast of it.
    obstacle = CircleObstacle(15.0, 3.0, 1.0)
    result = check_plan(straight_plan(0.0), ROAD, 5.0, (obstacle,), CAR)
    assert result.safe
    assert result.min_obstacle_clearance_m == pytest.approx(3.0 - 1.0 - CAR.half_width, abs=1e-9)
    hit = check_plan(straight_plan(2.0), ROAD, 5.0, (obstacle,), CAR)
    assert not hit.safe and "obstacle 1" in hit.reason


def test_the_check_is_dense_between_stages():
    # At 50 m/s the stages are 10 m apart; a small obstacle on the line at x = 5 m clears the
    # footprint at every stage (by 5 - 0.2 - half_length) but the body sweeps through it.
    plan = straight_plan(0.0, speed=50.0)
    small = CircleObstacle(5.0, 0.0, 0.2)
    at_stages = np.abs(plan.xy[:, 0] - 5.0) - 0.2 - CAR.half_length
    assert np.all(at_stages > 2.5)
    result = check_plan(plan, ROAD, 5.0, (small,), CAR)
    assert not result.safe and "obstacle 1" in result.reason


def test_moving_obstacles_are_checked_where_they_will_be():
    # A car ahead at 5 m/s in our lane, 30 m ahead: at 10 m/s we reach it after 6 s, beyond
    # the 3 s plan; at 20 m/s after 2 s, inside it.
    ahead = CircleObstacle(30.0, 0.0, 1.0, along=PathMotion(ROAD, 30.0, 0.0, 5.0))
    assert check_plan(straight_plan(0.0, speed=10.0), ROAD, 5.0, (ahead,), CAR).safe
    assert not check_plan(straight_plan(0.0, speed=20.0), ROAD, 5.0, (ahead,), CAR).safe
    # Its static twin at t = 0 would be hit by the slower plan too (30 m in 3 s).
    static = CircleObstacle(30.0, 0.0, 1.0)
    assert not check_plan(straight_plan(0.0, speed=10.0), ROAD, 5.0, (static,), CAR).safe


class _Scripted:
    """A planner returning scripted plans (warm state: how many it made)."""

    name = "scripted"

    def __init__(self, plans):
        self.plans, self.made = plans, 0

    def reset(self):
        """A script has no warm start to forget: it goes on with its next plan."""

    def plan(self, request):
        self.made += 1
        return self.plans[min(self.made, len(self.plans)) - 1]

    def snapshot(self):
        return self.made

    def restore(self, snapshot):
        self.made = snapshot


def _request(obstacles, time=0.0, speed=10.0):
    placed = tuple(place_obstacle(o, ROAD) for o in obstacles)
    state = np.array([speed * time, 0.0, 0.0, speed, 0.0, 0.0])
    return prepare_request(state, ROAD, ENV, 1.0, placed, time=time, s_hint=speed * time)


class _SafeWhenBraking(_Scripted):
    """Drives into the obstacle unless asked to stop (every speed target capped at 0)."""

    def plan(self, request):
        self.made += 1
        return self.plans[1] if request.speed_target_cap == 0.0 else self.plans[0]


def test_the_guard_returns_a_safe_alternative_and_lists_what_it_rejected():
    obstacle = CircleObstacle(20.0, 0.0, 1.0)
    unsafe, safe = straight_plan(0.0), replace(straight_plan(0.0, speed=4.0), cost=5.0)
    guard = SafetyGuard(_SafeWhenBraking([unsafe, safe]), ROAD, 5.0, CAR)
    plan = guard.plan(_request([obstacle]))
    assert check_plan(plan, ROAD, 5.0, (obstacle,), CAR).safe
    assert not plan.emergency and np.array_equal(plan.xy, safe.xy)
    # The first plan and the cold, obstacle-free and other-side starts were rejected, with
    # their reasons.
    reasons = [reason for _, reason in plan.rejected]
    assert len(reasons) == 4 and "obstacle 1" in reasons[0]
    assert [r.split(":")[0] for r in reasons[1:]] == [
        "cold start",
        "obstacle-free guess",
        "other side",
    ]


def test_the_emergency_plan_passes_whenever_the_previous_plan_did():
    # A wall of obstacles 40 m ahead: every scripted plan drives into it; the previous plan
    # (braking short of it) passed. The emergency plan brakes along it and passes too.
    wall = tuple(CircleObstacle(40.0, y, 1.0) for y in np.arange(-5.0, 5.1, 1.5))
    first = straight_plan(0.0, speed=5.0)
    assert check_plan(first, ROAD, 5.0, wall, CAR).safe  # 15 m in 3 s: short of the wall
    into_the_wall = straight_plan(0.0, speed=20.0, t0=0.2)
    guard = SafetyGuard(_Scripted([first] + [into_the_wall] * 10), ROAD, 5.0, CAR)
    assert guard.plan(_request(wall, speed=5.0)) is first
    emergency = guard.plan(_request(wall, time=0.2, speed=20.0))
    assert emergency.emergency
    assert check_plan(emergency, ROAD, 5.0, wall, CAR).safe
    # Hardest braking the envelope allows on a straight: the friction ellipse's alpha, the
    # polygon's braking rows at u_y = 0 (b / c for a row -c u_x +- u_y <= b) or a_min(v0),
    # whichever is smallest (at 20 m/s, the rows), integrated over 0.2 s.
    rows = [b / -row[0] for row, b in zip(ENV.polygon_a, ENV.polygon_b, strict=True) if row[0] < 0]
    expected = -min(ENV.alpha, *rows, abs(ENV.a_min(20.0)))
    assert np.diff(emergency.speed)[0] / 0.2 == pytest.approx(expected, rel=2e-3)


def test_the_runner_counts_unsafe_plans_of_an_unguarded_planner():
    """The qss-tracker ignores obstacles: it drives plans into one, and the runner says so."""
    from closed_loop.runner import RunConfig, run_closed_loop
    from closed_loop.summary import summarize
    from planner_qss import QssTracker

    road = ReferencePath.from_segments([Straight(120.0)])
    obstacle = CircleObstacle(60.0, 0.0, 1.0)
    result = run_closed_loop(
        QssTracker(road, ENV),
        road,
        ENV,
        start_speed=10.0,
        obstacles=(obstacle,),
        config=RunConfig(time_limit=8.0),
        half_width=4.0,
    )
    summary = summarize(result, "straight", "qss-tracker", ENV, 1.0, 10.0)
    assert summary.collisions == 1
    assert summary.unsafe_plans_driven > 0 and summary.plans_rejected == 0
    assert summary.half_width_m == 4.0 and summary.road_departures == 0
    # On the centreline of a straight the farthest corner is half_width + |lateral error|.
    assert summary.max_footprint_offset_m == pytest.approx(
        CAR.half_width + summary.lateral_error_max_m, abs=0.05
    )


def test_a_blocked_road_stops_the_car_without_contact_and_names_the_obstacle(tmp_path):
    """An obstacle wider than the road is valid input: the guarded MPC stops in front of it,
    the run ends stalled, and the summary names the obstacle that blocked it."""
    from experiments.comparison import run_planner
    from experiments.scenario import load_scenario

    scenario_file = tmp_path / "blocked.toml"
    scenario_file.write_text(
        'name = "blocked"\nstart_speed = 5.0\nhalf_width = 3.0\n'
        '[[segment]]\nkind = "straight"\nlength = 150.0\n'
        "[[obstacle]]\ns = 80.0\noffset = 1.5\nradius = 1.0\n"
        "[[obstacle]]\ns = 30.0\noffset = 0.0\nradius = 3.2\n"
    )
    _, summary = run_planner(load_scenario(scenario_file), "nlp", time_limit=30.0)
    assert summary.end_reason == "stalled"
    assert summary.collisions == 0 and summary.unsafe_plans_driven == 0
    assert summary.blocked_by == 2  # the 3.2 m circle across the 3 m half width
    assert summary.min_obstacle_clearance_m > 0.25


def test_a_plan_that_starts_beyond_the_edge_must_come_back_and_never_go_farther():
    """A corner 5.2 m out on a 5 m road (the car has left it): a plan that steers back onto
    the road passes; one that stays out, or goes farther out, does not."""
    beyond = straight_plan(5.2 - CAR.half_width)
    back = np.column_stack([np.zeros(16), np.linspace(0.0, -0.5, 16)])
    returning = replace(beyond, xy=beyond.xy + back)
    assert check_plan(returning, ROAD, 5.0, (), CAR, margin=0.25).safe
    staying = check_plan(beyond, ROAD, 5.0, (), CAR, margin=0.25)
    assert not staying.safe and "does not come back" in staying.reason
    farther = check_plan(replace(beyond, xy=beyond.xy - back), ROAD, 5.0, (), CAR, margin=0.25)
    assert not farther.safe and "off the road at t = 3.00 s" in farther.reason


def test_a_plan_that_starts_inside_an_obstacle_must_get_clear_and_never_go_deeper():
    """The footprint starts 0.2 m into a circle beside it (the car has touched it): driving
    on and away passes; standing still, or creeping toward it, does not."""
    touching = CircleObstacle(0.0, CAR.half_width - 0.2 + 1.0, 1.0)
    away = np.column_stack([np.zeros(16), np.linspace(0.0, -0.5, 16)])
    driving_on = straight_plan(0.0, speed=5.0)
    assert check_plan(
        replace(driving_on, xy=driving_on.xy + away), ROAD, 5.0, (touching,), CAR
    ).safe
    standing = replace(straight_plan(0.0, speed=0.0), speed=np.zeros(16))
    stuck = check_plan(standing, ROAD, 5.0, (touching,), CAR)
    assert not stuck.safe and "does not get clear" in stuck.reason
    deeper = check_plan(replace(standing, xy=standing.xy - away), ROAD, 5.0, (touching,), CAR)
    assert not deeper.safe and "m inside" in deeper.reason
