"""The stall escape (nearlimit.escape): a second, obstacle-free initial guess."""

from dataclasses import replace

import numpy as np
import pytest

from experiments.scenario import load_scenario
from nearlimit.car import CarGeometry
from nearlimit.envelope import identified_envelope
from nearlimit.escape import StallEscape, started_now
from nearlimit.guard import CHECK_MARGIN, SafetyGuard
from nearlimit.horizon import prepare_request
from nearlimit.models import PM, PMU, point_mass
from nearlimit.obstacles import CircleObstacle, place_obstacle
from nearlimit.path import ReferencePath, Straight
from nearlimit.plan_check import check_plan
from nearlimit.planning import Plan
from numerics.integrate import rk4_step
from planner_nlp import NlpPlanner
from tests.test_plan_check import _Scripted

ENV = identified_envelope()
# Met in closed loop on paper-obstacles at mu = 0.6: the car at 3 m/s, 16 m before the obstacle
# in the 135 deg turn, where every MPC stopped and stayed.
STALLED_STATE = [-145.746, 39.340, 3.2175, 2.9766, 0.5156, 0.0735]
STALLED_S0 = 328.62
SCENARIO = replace(load_scenario("paper-obstacles"), mu=0.6)


@pytest.fixture(scope="module")
def stalled_request():
    placed = tuple(place_obstacle(o, SCENARIO.path) for o in SCENARIO.obstacles)
    return prepare_request(
        np.array(STALLED_STATE), SCENARIO.path, ENV, 0.6, placed, time=28.1, s_hint=STALLED_S0
    )


@pytest.mark.parametrize("mode", ["converged", "realtime"])
def test_the_obstacle_free_guess_gets_the_car_moving_at_a_lower_cost(stalled_request, mode):
    plain = NlpPlanner(mode=mode, gamma=ENV.gamma).plan(stalled_request)
    escape = StallEscape(NlpPlanner(mode=mode, gamma=ENV.gamma))
    assert escape.holds_back(plain, stalled_request)
    plan = escape.plan(stalled_request)
    assert escape.escapes == 1 and plan.success
    assert plan.cost < 0.8 * plain.cost
    # It goes farther. (Since the stage parabolas are turned midway, docs/design.md pitfall
    # 30, the plain plan no longer stops here: it holds the car at 3.3 m/s, 11.4-11.6 m in
    # 3 s, where the escape's goes 12.3-13.1 m.)
    assert plan.sigma[-1] > plain.sigma[-1] + 0.5
    # The obstacle stays cleared: the footprint keeps the safety guard's margin from every
    # circle along the whole plan, sampled every 0.05 s. (The soft slack is not the measure:
    # with the parabolas opened for at least 5 m/s, pitfall 35, the real-time plan pays about
    # 50 of obstacle cost on a parabola wider than the grown circle, 0.95 m clear of it.)
    verdict = check_plan(
        plan,
        SCENARIO.path,
        SCENARIO.half_width,
        stalled_request.obstacle_circles,
        CarGeometry(),
        margin=CHECK_MARGIN,
    )
    assert verdict.safe, verdict.reason


def test_a_clear_road_never_triggers_the_escape(stalled_request):
    clear = replace(stalled_request, obstacles=(), obstacle_sigma=())
    escape = StallEscape(NlpPlanner(gamma=ENV.gamma))
    plan = escape.plan(clear)
    assert not escape.holds_back(plan, clear) and escape.escapes == 0


class _CountingPlanner:
    """Returns ``plans`` in turn; its warm state is the number of the last plan it made."""

    name = "counting"

    def __init__(self, plans):
        self.plans, self.made = list(plans), 0

    def reset(self):
        self.made = 0

    def plan(self, request):
        self.made += 1
        return self.plans[self.made - 1]

    def snapshot(self):
        return self.made

    def restore(self, snapshot):
        self.made = snapshot


def test_a_losing_second_guess_leaves_the_planner_warm_from_the_plan_driven(stalled_request):
    held_back = NlpPlanner(mode="converged", gamma=ENV.gamma).plan(stalled_request)
    first, obstacle_free, worse, worse_still = (
        replace(held_back, cost=c) for c in (10.0, 5.0, 20.0, 30.0)
    )
    inner = _CountingPlanner([first, obstacle_free, worse, worse_still] * 2)
    escape = StallEscape(inner)
    assert escape.plan(stalled_request) is first
    assert escape.escapes == 0
    # The next solve starts from the first plan (the one returned), not the discarded third.
    assert inner.snapshot() == 1
    assert escape.plan(stalled_request) is obstacle_free  # the next plan in turn after #1


def test_a_winning_second_guess_keeps_its_own_warm_start(stalled_request):
    held_back = NlpPlanner(mode="converged", gamma=ENV.gamma).plan(stalled_request)
    """The second guess is solved again while its cost falls (escape.FURTHER_SOLVES): the
    cheapest is returned and the planner is left warm from it, not from the one after."""
    first, obstacle_free, better, best, no_better = (
        replace(held_back, cost=c) for c in (10.0, 5.0, 2.0, 1.0, 3.0)
    )
    inner = _CountingPlanner([first, obstacle_free, better, best, no_better])
    escape = StallEscape(inner)
    assert escape.plan(stalled_request) is best
    assert escape.escapes == 1 and inner.snapshot() == 4


# --- started_now: a plan that stands first, started at once -------------------------------

STEP = 0.2  # s, the planners' stage length


def _point_mass_plan(controls: np.ndarray, start=(0.0, 0.0, 0.05, 0.0, 0.0), t0=3.0) -> Plan:
    """A point-mass plan rolled out with RK4 from ``start`` (a standing car) under ``controls``."""
    states = [np.array(start, dtype=float)]
    for control in controls:
        states.append(np.asarray(rk4_step(point_mass, states[-1], control, STEP)).ravel())
    states = np.array(states)
    return Plan(
        t=t0 + STEP * np.arange(len(states)),
        xy=states[:, [PM.X, PM.Y]],
        heading=states[:, PM.COURSE],
        speed=states[:, PM.V],
        accel=controls[:, PMU.TANGENTIAL],
        sigma=states[:, PM.S],
        states=states,
        controls=controls,
        model="point-mass",
        success=True,
        status="test",
    )


def _standing_then_moving(standing: int) -> Plan:
    moving = np.tile([1.5, -0.4], (15 - standing, 1))  # m/s^2: a_t, a_n (a gentle right turn)
    return _point_mass_plan(np.vstack([np.zeros((standing, 2)), moving]))


@pytest.mark.parametrize("standing", [1, 2])
def test_a_plan_that_stands_first_starts_at_once_along_the_same_motion(standing):
    plan = _standing_then_moving(standing)
    started = started_now(plan)
    assert started is not None
    np.testing.assert_array_equal(started.t, plan.t)
    # The motion is the original's from its last standing stage on, 0.2 s per stage earlier.
    np.testing.assert_allclose(started.xy[:-standing], plan.xy[standing:], atol=1e-12)
    np.testing.assert_allclose(started.speed[:-standing], plan.speed[standing:], atol=1e-12)
    assert started.speed[1] == pytest.approx(1.5 * STEP)  # moving in the first replan period
    # A trajectory of the model itself: rolled out again from the request's state with its
    # own controls (the tail's zero controls: straight on at the last speed), the same states.
    again = _point_mass_plan(started.controls, start=plan.states[0])
    np.testing.assert_allclose(again.states, started.states, atol=1e-9)


def test_plans_that_move_at_once_or_never_are_not_started():
    assert started_now(_standing_then_moving(0)) is None
    assert started_now(_point_mass_plan(np.zeros((15, 2)))) is None
    assert started_now(replace(_standing_then_moving(2), model="double-integrator")) is None


def test_the_guard_drives_the_started_plan_only_when_it_passes_the_check():
    road = ReferencePath.from_segments([Straight(100.0)])
    plan = _standing_then_moving(2)
    state = np.array([0.0, 0.0, 0.05, 0.0, 0.0, 0.0])
    request = prepare_request(state, road, ENV, 1.0, (), time=plan.t[0], s_hint=0.0)
    guard = SafetyGuard(_Scripted([plan]), road, 5.0, CarGeometry())
    driven = guard.plan(request)
    np.testing.assert_allclose(driven.xy[:-2], plan.xy[2:], atol=1e-12)
    # An obstacle just past the original plan's end, on its heading: the started plan's tail,
    # 0.4 s longer along that heading, reaches it; the original stays clear and is driven.
    end_heading = np.array([np.cos(plan.heading[-1]), np.sin(plan.heading[-1])])
    centre = plan.xy[-1] + (CarGeometry().half_length + CHECK_MARGIN + 0.6) * end_heading
    beyond = place_obstacle(CircleObstacle(float(centre[0]), float(centre[1]), 0.3), road)
    request = prepare_request(state, road, ENV, 1.0, (beyond,), time=plan.t[0], s_hint=0.0)
    guard = SafetyGuard(_Scripted([plan]), road, 5.0, CarGeometry())
    assert guard.check(plan, request).safe
    assert not guard.check(started_now(plan), request).safe
    driven = guard.plan(request)
    np.testing.assert_array_equal(driven.xy, plan.xy)
