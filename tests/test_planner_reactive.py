"""planner_reactive: the CommonRoad reactive planner behind our Planner contract. Its plans
follow the reference on a clear road under the QSS speeds and inside the envelope, pass a
static and a moving obstacle clear of the footprint (checked by nearlimit.plan_check, which
knows nothing of CommonRoad), fall back as documented when no sample is left; without the
CommonRoad packages the project leaves it out and says what to install."""

import sys

import numpy as np
import pytest

from closed_loop.car import car_geometry
from experiments.planners import COMPARED, UnknownPlannerError, compared_planners, make_planner
from experiments.scenario import load_scenario
from nearlimit.envelope import identified_envelope
from nearlimit.guard import SafetyGuard
from nearlimit.horizon import prepare_request
from nearlimit.obstacles import CircleObstacle, place_obstacle
from nearlimit.path import Arc, ReferencePath, Straight
from nearlimit.plan_check import check_plan
from nearlimit.qss import qss_profile
from planner_qss import QssTracker
from planner_reactive import ReactivePlanner, ReactiveSettings, missing_packages
from planner_reactive.extra import INSTALL_HINT
from planner_reactive.limits import within_envelope, within_qss
from sim.vehicle import VehicleParams

ENV = identified_envelope()
CAR = car_geometry(VehicleParams())
HALF_WIDTH = 5.0
STRAIGHT = ReferencePath.from_segments([Straight(400.0)])
CURVE_AHEAD = ReferencePath.from_segments([Straight(40.0), Arc(20.0, np.pi), Straight(100.0)])

needs_commonroad = pytest.mark.skipif(
    bool(missing_packages()),
    reason=f"the CommonRoad packages ({', '.join(missing_packages())}) are not installed: "
    f"{INSTALL_HINT}",
)


def _request(path, s, speed, obstacles=(), time=0.0, heading_offset=0.0):
    xy = path.position(s)
    placed = tuple(place_obstacle(o, path, time=time) for o in obstacles)
    return prepare_request(
        [xy[0], xy[1], float(path.heading_at(s)) + heading_offset, speed, 0.0, 0.0],
        path,
        ENV,
        1.0,
        placed,
        time=time,
        s_hint=s,
        road_half_width=HALF_WIDTH,
    )


@pytest.fixture(scope="module")
def straight():
    return ReactivePlanner(STRAIGHT, HALF_WIDTH, CAR)


def _finite_difference_accelerations(plan):
    """(tangential, normal) accelerations m/s^2 and speeds m/s at the plan's inner samples,
    from its positions and speeds alone."""
    step = np.diff(plan.xy, axis=0)
    distance = np.hypot(step[:, 0], step[:, 1])
    course = np.unwrap(np.arctan2(step[:, 1], step[:, 0]))
    curvature = np.diff(course) / (0.5 * (distance[1:] + distance[:-1]))
    speed = plan.speed[1:-1]
    tangential = (plan.speed[2:] - plan.speed[:-2]) / (plan.t[2:] - plan.t[:-2])
    return tangential, speed**2 * curvature, speed


@needs_commonroad
def test_on_a_clear_straight_it_follows_the_reference_and_speeds_up_at_the_envelopes_rate(
    straight,
):
    straight.reset()
    request = _request(STRAIGHT, 10.0, 12.0)
    plan = straight.plan(request)
    assert plan.success and not plan.fallback
    assert plan.t == pytest.approx(request.time + 0.1 * np.arange(31))
    _, lateral = STRAIGHT.project(plan.xy, s_hint=plan.s0 + plan.sigma)
    assert np.max(np.abs(lateral)) < 0.02
    gained = np.diff(plan.speed)
    assert np.all(gained >= -1e-9) and plan.speed[-1] > 12.0 + 1.0  # far under the QSS: faster
    assert np.all(gained <= ENV.a_max(plan.speed[:-1]) * 0.1 + 1e-9)


@pytest.mark.parametrize(("s", "speed"), [(5.0, 18.0), (30.0, 14.0)])
@needs_commonroad
def test_into_a_curve_the_speeds_stay_under_the_qss_and_inside_the_envelope(s, speed):
    """From 35 m before the R = 20 m half circle (QSS 12.8 m/s) it brakes; from 10 m before
    it corners at most of the lateral grip, every returned sample inside the envelope."""
    planner = ReactivePlanner(CURVE_AHEAD, HALF_WIDTH, CAR)
    plan = planner.plan(_request(CURVE_AHEAD, s, speed))
    assert plan.success
    qss = qss_profile(CURVE_AHEAD, ENV, start_speed=np.inf)
    s_plan, _ = CURVE_AHEAD.project(plan.xy, s_hint=plan.s0 + plan.sigma)
    assert np.all(plan.speed <= qss.speed_at(s_plan) + 1e-6)
    assert plan.speed[-1] < qss.speed_at(60.0)  # it braked for the half circle
    v, curvature = plan.speed[1:], plan.states[1:, 0]  # the returned samples, k = 1..N
    margins = ENV.margins(np.column_stack([plan.accel, v**2 * curvature]), v)
    assert margins.min() >= 0.0
    tangential, normal, v_inner = _finite_difference_accelerations(plan)  # from the positions
    ellipse = ENV.margins(np.column_stack([tangential, normal]), v_inner)[:, 0]
    assert ellipse.min() >= -0.2  # within the differences' error at transitions
    if s == 30.0:
        assert np.max(np.abs(normal)) > 0.8 * ENV.beta  # it corners near the limit


@needs_commonroad
def test_a_static_obstacle_on_the_reference_is_passed_clear_of_the_footprint(straight):
    obstacle = CircleObstacle(40.0, 0.0, 1.0)
    straight.reset()
    plan = straight.plan(_request(STRAIGHT, 10.0, 14.0, (obstacle,)))
    assert plan.success
    verdict = check_plan(plan, STRAIGHT, HALF_WIDTH, (obstacle,), CAR)
    assert verdict.safe, verdict.reason
    assert verdict.min_obstacle_clearance_m >= 0.15  # it keeps the 0.25 m margin at 0.1 s
    assert plan.xy[-1, 0] > obstacle.x + CAR.half_length + obstacle.radius  # went past it


@needs_commonroad
def test_a_moving_obstacle_is_avoided_where_it_will_be(straight):
    oncoming = CircleObstacle(75.0, 0.0, 1.0, vx=-10.0)
    request = _request(STRAIGHT, 10.0, 15.0, (oncoming,))
    frozen = CircleObstacle(75.0, 0.0, 1.0)
    ahead = QssTracker(STRAIGHT, ENV).plan(request)  # straight on along the reference
    assert check_plan(ahead, STRAIGHT, HALF_WIDTH, (frozen,), CAR).safe
    assert not check_plan(ahead, STRAIGHT, HALF_WIDTH, (oncoming,), CAR).safe
    straight.reset()
    plan = straight.plan(request)
    assert plan.success
    verdict = check_plan(plan, STRAIGHT, HALF_WIDTH, (oncoming,), CAR)
    assert verdict.safe, verdict.reason


@needs_commonroad
def test_no_feasible_sample_falls_back_to_braking_or_to_the_previous_plan(straight):
    wall = CircleObstacle(25.0, 0.0, 6.0)  # across the whole road, too close to stop for
    straight.reset()
    plan = straight.plan(_request(STRAIGHT, 10.0, 15.0, (wall,)))
    assert plan.fallback and not plan.success and plan.status == "no sample"
    assert "no sample" in plan.message
    t = plan.t - plan.t[0]
    assert plan.speed == pytest.approx(np.maximum(15.0 - 6.0 * t, 0.0), abs=1e-9)

    straight.reset()
    clear = straight.plan(_request(STRAIGHT, 10.0, 15.0))
    assert clear.success
    blocked = _request(STRAIGHT, 11.5, 15.0, (wall,), time=0.1)
    plan = straight.plan(blocked)
    assert plan.fallback and not plan.success
    for time, xy in zip(plan.t, plan.xy, strict=True):
        if time <= clear.t[-1]:
            assert xy == pytest.approx(clear.sample(time)[0], abs=1e-9)


@needs_commonroad
def test_a_state_the_library_cannot_take_falls_back_with_its_message(straight):
    straight.reset()
    plan = straight.plan(_request(STRAIGHT, 10.0, 12.0, heading_offset=np.pi))
    assert plan.fallback and "commonroad_rp failed" in plan.message


@needs_commonroad
def test_a_road_too_narrow_for_the_car_is_refused():
    with pytest.raises(ValueError, match="no lateral room"):
        ReactivePlanner(STRAIGHT, CAR.half_width + 0.1, CAR)


@needs_commonroad
def test_by_name_it_runs_behind_the_safety_guard_and_not_the_stall_escape():
    planner = make_planner("reactive", ENV, scenario=load_scenario("paper-obstacles"))
    assert isinstance(planner, SafetyGuard) and isinstance(planner.planner, ReactivePlanner)
    bare = make_planner(
        "reactive", ENV, scenario=load_scenario("paper-obstacles"), safety_guard=False
    )
    assert isinstance(bare, ReactivePlanner)


def test_without_the_commonroad_packages_compare_leaves_it_out_and_says_what_to_install(
    monkeypatch,
):
    if not missing_packages():
        assert compared_planners() == [*COMPARED, "reactive"]
    monkeypatch.setitem(sys.modules, "commonroad_rp", None)  # import commonroad_rp fails
    assert missing_packages() == ("commonroad_rp",)
    assert compared_planners() == list(COMPARED)
    with pytest.raises(UnknownPlannerError, match=r"pip install -e '\.\[commonroad\]'"):
        make_planner("reactive", ENV, scenario=load_scenario("paper-obstacles"))


def test_the_envelope_check_is_the_friction_ellipse_at_each_samples_speed():
    speed = np.full(5, 20.0)
    lateral_limit = ENV.beta / 20.0**2  # 1/m: v^2 kappa = beta
    accel = np.zeros(5)
    assert within_envelope(ENV, speed, accel, np.full(5, 0.99 * lateral_limit))
    assert not within_envelope(ENV, speed, accel, np.full(5, 1.01 * lateral_limit))
    braking = np.full(5, ENV.a_min(20.0) - 0.1)
    assert not within_envelope(ENV, speed, braking, np.zeros(5))
    outside_at_start = np.array([2 * lateral_limit, 0, 0, 0, 0])  # the state is given
    assert within_envelope(ENV, speed, accel, outside_at_start)


def test_the_qss_check_allows_the_starting_excess_and_never_more():
    qss = np.array([10.0, 10.0, 9.0, 9.0])
    assert within_qss(np.array([11.0, 11.0, 10.0, 9.5]), qss)
    assert not within_qss(np.array([11.0, 11.0, 10.5, 9.5]), qss)
    assert not within_qss(np.array([9.0, 9.5, 9.5, 9.0]), qss)


def test_settings_say_what_is_wrong_and_match_the_plant():
    assert ReactiveSettings().max_steer_rate == VehicleParams().max_steer_rate
    with pytest.raises(ValueError, match="whole number"):
        ReactiveSettings(horizon=3.05)
    with pytest.raises(ValueError, match="t_min"):
        ReactiveSettings(t_min=0.1)
    with pytest.raises(ValueError, match="first_level"):
        ReactiveSettings(levels=2, first_level=2)
