"""A second initial guess when a plan holds back in front of an obstacle (beyond the paper).

The soft parabola cost has a local optimum in front of an obstacle: standing still keeps every
stage outside the parabola, and a warm-started solver, whose steps are local, never starts the
lateral move that passing needs (measured on paper-obstacles at mu = 0.6: every MPC stopped
12 m before the obstacle in the 135 deg turn). :class:`StallEscape` wraps a planner: when a
plan with obstacles in its request falls short of its own speed targets by more than
``shortfall`` of them on average, it plans once without the obstacles, warm-starts the planner
from that plan, plans again with them (a few times while the cost falls,
:func:`from_obstacle_free_guess`), and keeps the cheaper of the two (costs on the same
nonlinear problem). On the stalled request above the IPOPT costs were 765 (cold) and 518 (from
the obstacle-free guess).
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from nearlimit.planning import Plan, PlanRequest, WarmStartedPlanner

logger = logging.getLogger(__name__)


FURTHER_SOLVES = 3  # solves of the same request after the obstacle-free guess, while the
# cost falls: the real-time iteration cap is for a warm start near the optimum, and from a
# guess that drives through the obstacle it is not. Measured on random:23 at mu 0.7 (nlp
# stopped 9.3 m before an obstacle in a curve): cost 153 611 after the first solve, 875 after
# the second, 803 after the third (IPOPT: 778; standing still: 1221).


def without_obstacles(request: PlanRequest) -> PlanRequest:
    """The same request on a clear road."""
    return replace(request, obstacles=(), obstacle_sigma=(), obstacle_circles=(), swerve_moves=())


def from_obstacle_free_guess(
    planner: WarmStartedPlanner, request: PlanRequest, further: int = FURTHER_SOLVES
) -> Plan:
    """Plan ``request`` from the plan of the same request on a clear road, then solve it again
    from each result up to ``further`` times while its cost falls; the planner is left warm
    from the plan returned."""
    planner.plan(without_obstacles(request))
    best = planner.plan(request)
    for _ in range(further):
        kept = planner.snapshot()
        again = planner.plan(request)
        if not (again.success and again.cost < best.cost):
            planner.restore(kept)
            break
        best = again
    return best


class StallEscape:
    """``planner`` with the escape of the module docstring; a :class:`Planner` itself."""

    def __init__(self, planner: WarmStartedPlanner, shortfall: float = 0.3):
        self.planner = planner
        self.shortfall = shortfall
        self.name = planner.name
        self.escapes = 0  # plans where the second guess won

    def reset(self) -> None:
        self.planner.reset()

    def snapshot(self) -> object:
        return self.planner.snapshot()

    def restore(self, snapshot: object) -> None:
        self.planner.restore(snapshot)

    def holds_back(self, plan: Plan, request: PlanRequest) -> bool:
        """True when the plan's speeds fall short of its targets by more than ``shortfall``
        of them on average (plans without targets never do)."""
        if not request.obstacles or not plan.success or plan.speed_target.size == 0:
            return False
        missing = np.maximum(plan.speed_target - plan.speed[1:], 0.0)
        return float(np.mean(missing)) > self.shortfall * float(np.mean(plan.speed_target))

    def plan(self, request: PlanRequest) -> Plan:
        first = self.planner.plan(request)
        if not self.holds_back(first, request):
            return first
        after_first = self.planner.snapshot()
        second = from_obstacle_free_guess(self.planner, request)
        if second.success and second.cost < first.cost:
            self.escapes += 1
            logger.info(
                "%s at t = %.2f s: obstacle-free guess, cost %.1f instead of %.1f",
                self.name,
                request.time,
                second.cost,
                first.cost,
            )
            return second
        self.planner.restore(after_first)  # the next request starts from the plan driven
        return first
