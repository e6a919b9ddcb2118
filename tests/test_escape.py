"""The stall escape (nearlimit.escape): a second, obstacle-free initial guess."""

from dataclasses import replace

import numpy as np
import pytest

from experiments.scenario import load_scenario
from nearlimit.car import CarGeometry
from nearlimit.envelope import identified_envelope
from nearlimit.escape import StallEscape
from nearlimit.guard import CHECK_MARGIN
from nearlimit.horizon import prepare_request
from nearlimit.obstacles import place_obstacle
from nearlimit.plan_check import check_plan
from planner_nlp import NlpPlanner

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
    clear = replace(stalled_request, obstacles=(), obstacle_sigma=(), swerve_moves=())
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
