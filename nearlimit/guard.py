"""The safety guard: no plan is driven before it passes the plan check (beyond the paper).

:class:`SafetyGuard` wraps an MPC planner (as the stall escape does). Each plan is checked
densely (:func:`nearlimit.plan_check.check_plan`: footprint against every obstacle at its
predicted position, corners within the road's half width). A plan that fails is rejected and
other starts are tried, each from the planner's state before the first solve:

1. a cold start: the planner's own first guess (coasting from the current state), without
   the warm start; a warm start shifted from the previous plan can lead the real-time SQP
   far from the optimum the cold start finds (measured on paper-obstacles: cost 36 000, the
   plan 1.4 m into the first obstacle and 0.6 m off the road, where the cold start's cost
   was 400 and its plan safe);
2. the obstacle-free guess: plan once on a clear road, then again with the obstacles from
   there, a few times while the cost falls (the stall escape's second start,
   :func:`nearlimit.escape.from_obstacle_free_guess`);
3. the other passing side of the nearest obstacle (its parabola mirrored);
4. a braking guess: the same request with its speed targets lowered to a stop.

Of the plans that pass, the cheapest of the same request (the cold start, the obstacle-free
guess) is returned; failing those, the braking guess; failing that, the other side; the
planner is left warm from the plan returned. The braking guess and the other side solve other
problems (targets at zero, a mirrored parabola), whose costs do not compare with the request's
(the braking guess's targets at zero make its cost the largest by far), and the next request
is posed on the first side again: taking the other side whenever it was cheaper made nlp
alternate sides toward an obstacle on random:6 at 16-22 m/s and hit it. When none
passes, the guard returns an **emergency plan**: the hardest braking the friction ellipse
leaves with the path's curvature (:func:`nearlimit.fallback.grip_braking`: braking at
|a_min| in a curve took the grip the car needed to stay on it, and it ran off the road), along
the last plan that passed (its path, re-timed) or along the reference, the first that passes
the check; when neither does, the brake that also steers clear (:mod:`nearlimit.emergency`:
an oncoming obstacle is not escaped by braking alone). It is flagged ``emergency=True``.
Every rejected plan and its reason travel with the returned plan (``Plan.rejected``), for
the run summary and Rerun.
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from nearlimit.car import CarGeometry
from nearlimit.emergency import swerving_brakes
from nearlimit.escape import from_obstacle_free_guess
from nearlimit.fallback import grip_braking_plan
from nearlimit.obstacles import moved
from nearlimit.path import ReferencePath
from nearlimit.plan_check import PlanCheck, check_plan, stage_courses
from nearlimit.planning import Plan, PlanRequest, WarmStartedPlanner

logger = logging.getLogger(__name__)

STANDING_SPEED = 1.0  # m/s, below this a car braking in an emergency is taken as stopped
CHECK_MARGIN = 0.25  # m, the guard's plans keep this from obstacles and the road's edges: the
# car tracks a swerve within about that (measured: with 0, 1 of 14 runs touched an obstacle
# while driving only plans that had passed)


PREFERENCE = {"braking guess": 1, "other side": 2}  # the other starts are 0: the same request


def other_side(request: PlanRequest) -> PlanRequest | None:
    """The request with its nearest obstacle passed on the other side (None without one),
    and with it every obstacle on its side that overlaps it along the path where they stand
    (:mod:`nearlimit.shared_sides`: flipped alone it would ask the car between them; a
    request without ``obstacle_sigma`` flips the nearest alone). Its swerve zones are sized
    for a car on the path (no ``swerve_moves``: the moves were for the sides before)."""
    if not request.obstacles:
        return None
    nearest, sigma = request.obstacles[0], request.obstacle_sigma
    located = len(sigma) == len(request.obstacles)
    partners = [0] + [
        i
        for i, p in enumerate(request.obstacles[1:], start=1)
        if located
        and p.side == nearest.side
        and abs(sigma[i] - sigma[0]) < p.half_length + nearest.half_length
    ]
    flipped = list(request.obstacles)
    for i in partners:
        p = flipped[i]
        flipped[i] = moved(p, p.centre, p.axis_heading, side=-p.side)
    return replace(request, obstacles=tuple(flipped), swerve_moves=())


def braking_targets(request: PlanRequest) -> PlanRequest:
    """The request with every stage's speed target capped at zero: the planner brakes as hard
    as its cost says. (Setting v_max = 0 alone, as this once did, left the per-stage targets as
    they were and shrank the swerve zones that v_max sizes: the "braking guess" asked for more
    speed, and on paper-obstacles it was driven into the first half circle at 19.8 m/s.)"""
    return replace(request, speed_target_cap=0.0)


def along(plan: Plan, distance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (n, 2) and course angles (n,) at ``distance`` (n,) m along ``plan``'s
    positions from its first, continued straight past its end (the course of each stage as
    the plan check takes it, :func:`~nearlimit.plan_check.stage_courses`)."""
    cumulative = _travelled(plan)
    heading = stage_courses(plan.xy, plan.heading)
    inside = np.minimum(distance, cumulative[-1])
    xy = np.column_stack(
        [np.interp(inside, cumulative, plan.xy[:, 0]), np.interp(inside, cumulative, plan.xy[:, 1])]
    )
    k = np.clip(np.searchsorted(cumulative, inside, side="right") - 1, 0, len(heading) - 1)
    beyond = (distance - inside)[:, None]
    course = heading[k]
    return xy + beyond * np.column_stack([np.cos(course), np.sin(course)]), course


class SafetyGuard:
    """``planner`` guarded by the plan check (module docstring); a Planner itself."""

    def __init__(
        self,
        planner: WarmStartedPlanner,
        path: ReferencePath,
        half_width: float,
        car: CarGeometry,
        margin: float = CHECK_MARGIN,
    ):
        self.planner = planner
        self.path = path
        self.half_width = half_width
        self.car = car
        self.margin = margin
        self.name = planner.name
        self._last_safe: Plan | None = None
        self._last_emergency: Plan | None = None  # the last plan returned, when an emergency one

    def reset(self) -> None:
        self.planner.reset()
        self._last_safe = None
        self._last_emergency = None

    def snapshot(self) -> object:
        return self.planner.snapshot(), self._last_safe, self._last_emergency

    def restore(self, snapshot: object) -> None:
        inner, self._last_safe, self._last_emergency = snapshot
        self.planner.restore(inner)

    def check(self, plan: Plan, request: PlanRequest) -> PlanCheck:
        return check_plan(
            plan,
            self.path,
            self.half_width,
            request.obstacle_circles + request.passed_circles,
            self.car,
            self.margin,
        )

    def _alternatives(self, request: PlanRequest, start: object):
        """(name, plan) of each other start, every one from the state before the first solve.
        When the car has been brought almost to a stop by emergency plans (its last plan was
        one, and it is slower than ``STANDING_SPEED``), only the cold start is tried: in front of
        a blocked road every start fails at every replanning, and the others cost four solves
        each time for nothing. (Cutting them as soon as the guard brakes, at any speed, left
        nlp stalled on paper-obstacles: 118 emergency plans instead of 50.) ``start`` is the
        planner's snapshot from before the first solve."""
        self.planner.reset()
        yield "cold start", self.planner.plan(request)
        if self._last_emergency is not None and request.v0 < STANDING_SPEED:
            return
        if request.obstacles:
            self.planner.restore(start)
            yield "obstacle-free guess", from_obstacle_free_guess(self.planner, request)
            flipped = other_side(request)
            self.planner.restore(start)
            yield "other side", self.planner.plan(flipped)
        self.planner.restore(start)
        yield "braking guess", self.planner.plan(braking_targets(request))

    def plan(self, request: PlanRequest) -> Plan:
        before = self.planner.snapshot()
        first = self.planner.plan(request)
        verdict = self.check(first, request)
        if verdict.safe:
            self._last_safe, self._last_emergency = first, None
            return first
        rejected = [(first, verdict.reason)]
        best: tuple[tuple[int, float], Plan, object] | None = None
        self.planner.restore(before)
        for name, candidate in self._alternatives(request, before):
            result = self.check(candidate, request)
            if not result.safe:
                rejected.append((candidate, f"{name}: {result.reason}"))
                continue
            cost = candidate.cost if np.isfinite(candidate.cost) else np.inf
            rank = (PREFERENCE.get(name, 0), cost)
            if best is None or rank < best[0]:
                best = (rank, candidate, self.planner.snapshot())
        if best is not None:
            _, plan, state = best
            self.planner.restore(state)
            self._last_safe, self._last_emergency = plan, None
            return replace(plan, rejected=tuple(rejected))
        self.planner.restore(before)
        emergency = self.emergency_plan(request)
        self._last_emergency = emergency
        logger.info(
            "%s at t = %.2f s: no plan passed the check (%s); emergency braking",
            self.name,
            request.time,
            rejected[0][1],
        )
        return replace(emergency, rejected=tuple(rejected))

    def emergency_plan(self, request: PlanRequest) -> Plan:
        """Hardest braking (module docstring), in this order of preference: braking along the
        last emergency plan (when the last plan returned was one: the manoeuvre goes on), the
        last safe plan or the reference, the first that passes the check; else the swerving
        brake that passes with the most room (:func:`nearlimit.emergency.swerving_brakes`);
        else, of the candidates that keep out of contact, a straight one before a swerve, the
        one with the most room; else the one with the most room."""
        reference = replace(
            grip_braking_plan(
                request, "emergency", status="emergency", message="no plan passed the check"
            ),
            emergency=True,
        )
        straight = [
            self._retimed(previous, reference)
            for previous in (self._last_emergency, self._last_safe)
            if previous is not None
        ] + [reference]
        ranked = []
        for plan in straight:
            verdict = self.check(plan, request)
            if verdict.safe:
                return plan
            ranked.append((self.room(verdict), 1, plan))
        swerves = swerving_brakes(request, self.half_width, self.car, self.margin)
        ranked += [(self.room(self.check(plan, request)), 0, plan) for plan in swerves]
        passing = [entry for entry in ranked if entry[1] == 0 and entry[0] >= self.margin]
        if passing:
            return max(passing, key=lambda entry: entry[0])[2]
        return max(ranked, key=lambda entry: (entry[0] >= 0.0, entry[1], entry[0]))[2]

    def _retimed(self, previous: Plan, braking: Plan) -> Plan:
        """``braking``'s speeds along ``previous``'s positions from where the car is on it now
        (continued straight past its end)."""
        distance_now = np.interp(braking.t[0], previous.t, _travelled(previous))
        xy, course = along(previous, distance_now + braking.sigma)
        return replace(braking, xy=xy, heading=course)

    def room(self, verdict: PlanCheck) -> float:
        """m, how far a checked plan's footprint stays from contact: its clearance to the
        nearest obstacle or to the road's edge, the smaller (negative: inside or beyond)."""
        return min(
            verdict.min_obstacle_clearance_m, self.half_width - verdict.max_footprint_offset_m
        )


def _travelled(plan: Plan) -> np.ndarray:
    """(K+1,) m travelled along the plan's positions up to each stage."""
    step = np.diff(plan.xy, axis=0)
    return np.concatenate([[0.0], np.cumsum(np.hypot(step[:, 0], step[:, 1]))])
