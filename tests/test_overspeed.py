"""The MPC cost's overspeed term (nearlimit.cost.MpcWeights.overspeed, docs/design.md
pitfall 32): a speed above a stage's target costs w_v + w_over per (m/s)^2, one below it w_v.

On paper-obstacles' approach to its first obstacle (16 m/s, 0.5 m left of the path, the
first half circle 40 m ahead) the symmetric cost of the paper lets both MPCs plan 0.9-1.1 m/s
above their own QSS targets (1.5-1.7 m/s before the stages stopped seeing the second obstacle
across the half circle's entry, docs/design.md pitfall 46): the obstacle's parabola pulls the
plan forward, and the plan pays for it with braking at the whole envelope later. The
overspeed term more than halves that (to about 0.02 m/s). The request tracks the path, not
the passing line (docs/design.md pitfall 49), as when this was measured: with the passing
line the stages beside the obstacle no longer resist it and scp's symmetric overshoot is
0.77 m/s.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from nearlimit.cost import MpcWeights
from nearlimit.envelope import identified_envelope
from nearlimit.horizon import prepare_request, stage_speed_bounds
from nearlimit.obstacles import CircleObstacle, place_obstacle
from nearlimit.path import paper_path
from planner_convex import ScpPlanner, ScpSettings
from planner_nlp import NlpPlanner, NlpSettings

ENV = identified_envelope()
PAPER = paper_path()


def _approach_request():
    """16 m/s at s = 20 m, 0.5 m left of the path and 0.1 rad to its left, with
    paper-obstacles' first two obstacles (s = 45 m and 92 m) and its 5 m road."""
    xy = PAPER.offset_point(20.0, 0.5)
    state = [xy[0], xy[1], float(PAPER.heading_at(20.0)) + 0.1, 16.0, 0.0, 0.0]
    obstacles = tuple(
        place_obstacle(CircleObstacle(*PAPER.offset_point(s, offset), 1.0), PAPER)
        for s, offset in ((45.0, -0.4), (92.0, 0.6))
    )
    request = prepare_request(
        state, PAPER, ENV, 1.0, obstacles=obstacles, s_hint=20.0, road_half_width=5.0
    )
    return replace(request, passing_line=False)


def _planner(kind: str, overspeed: float):
    weights = MpcWeights(overspeed=overspeed)
    if kind == "nlp":
        settings = NlpSettings(weights=weights)
        return NlpPlanner(model="point-mass", mode="converged", gamma=ENV.gamma, settings=settings)
    return ScpPlanner(gamma=ENV.gamma, model="point-mass", settings=ScpSettings(weights=weights))


def _excess(plan) -> float:
    """m/s, the plan's largest speed above its stage's target."""
    return float(np.max(plan.speed[1:] - plan.speed_target))


@pytest.mark.parametrize("kind", ["nlp", "scp"])
def test_the_overspeed_term_keeps_plans_nearer_their_targets(kind):
    request = _approach_request()
    symmetric = _planner(kind, 0.0).plan(request)
    weighted = _planner(kind, MpcWeights().overspeed).plan(request)
    assert _excess(symmetric) > 0.8  # the paper's cost does overshoot here
    assert _excess(weighted) < 0.6 * _excess(symmetric)


@pytest.mark.parametrize("kind", ["nlp", "scp"])
def test_the_overspeed_cost_is_the_squared_excess_over_the_targets(kind):
    """The term each planner reports is w_over sum_k max(v_k - target_k, 0)^2 of its own
    plan, computed here from the plan's speeds and targets: planner_nlp's targets are fixed
    at its guess's arc lengths for the solve (``Plan.speed_target``), planner_convex reports
    the nonlinear cost with the targets at the plan's own arc lengths. The targets are capped
    at 12 m/s, 4 m/s below the car's speed, so that the plans overshoot them."""
    weights = MpcWeights()
    request = replace(_approach_request(), speed_target_cap=12.0)
    planner = _planner(kind, weights.overspeed)
    plan = planner.plan(request)
    factor = planner.settings.stage_speed_factor
    targets = (
        plan.speed_target
        if kind == "nlp"
        else stage_speed_bounds(request, plan.sigma, speed_factor=factor)
    )
    above = np.maximum(plan.speed[1:] - targets, 0.0)
    assert np.any(above > 0.05)
    assert plan.cost_terms["overspeed"] == pytest.approx(
        weights.overspeed * float(np.sum(above**2)), rel=1e-6, abs=1e-9
    )
