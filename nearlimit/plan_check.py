"""Every plan checked before it is driven: footprint against obstacles and the road's edges.

A plan passes when, sampled at most ``spacing`` s apart over its whole horizon (not only at
its stages), the car's footprint rectangle (:class:`nearlimit.car.CarGeometry`, centred on
the centre of gravity and turned to the plan's course angle) keeps ``margin`` m from every
obstacle circle at that obstacle's predicted position at the same time
(:meth:`~nearlimit.obstacles.CircleObstacle.centre_at`), and each of its corners stays within
``half_width`` - ``margin`` m of the reference path. A plan that starts inside the margin
(the car is already there: stopped near the road's edge or an obstacle) is held to where it
starts instead: it may not come closer to that obstacle, or farther out toward that edge,
than at its first sample; else a car that stopped within the margin could never move again.
A plan that starts with the footprint inside an obstacle or with a corner beyond the road's
edge (the car has touched it or left the road: a tracking error, a slide) may not go deeper
or farther out, and must end clear of it: else no plan would pass and the car could only
brake to a stop where it is.

The course angle is the direction of the planned motion (from the planned positions), not
the planned heading: the double integrator's heading carries little physical meaning
(docs/design.md, pitfall 6), and the car's body follows its velocity within its sideslip.
A corner's lateral offset is the centre's offset plus the corner's position across the path
tangent at the closest point (exact on a straight; on a curve of radius R the error is of
order half_length^2 / (2 R), 0.13 m at R = 20 m, on the conservative side for the outer
corners).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nearlimit.car import CarGeometry
from nearlimit.obstacles import CircleObstacle, footprint_clearance
from nearlimit.path import ReferencePath
from nearlimit.planning import Plan

CHECK_SPACING = 0.05  # s, largest time between two checked samples of a plan


@dataclass(frozen=True)
class PlanCheck:
    """The verdict on one plan."""

    safe: bool
    reason: str  # empty when safe; else what failed first, where and when
    min_obstacle_clearance_m: float  # footprint to the nearest circle (inf without obstacles)
    max_footprint_offset_m: float  # farthest corner from the path, m (road edge at half_width)


def sample_times(plan: Plan, spacing: float = CHECK_SPACING) -> np.ndarray:
    """(n,) times covering the plan from its first to its last time, at most ``spacing`` apart."""
    count = max(int(np.ceil((plan.t[-1] - plan.t[0]) / spacing)), 1) + 1
    return np.linspace(plan.t[0], plan.t[-1], count)


def stage_courses(xy: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """(K,) rad: the direction of motion from each stage of ``xy`` (K+1, 2) m to the next;
    ``heading`` (K+1,) rad where the plan stands still (less than 1 cm between stages)."""
    step = np.diff(xy, axis=0)
    moving = np.hypot(step[:, 0], step[:, 1]) > 0.01
    return np.where(moving, np.arctan2(step[:, 1], step[:, 0]), heading[:-1])


def course_angles(plan: Plan, t: np.ndarray) -> np.ndarray:
    """(n,) rad: direction of the planned motion at times ``t`` (:func:`stage_courses`, the
    planned heading where the plan stands still)."""
    angle = stage_courses(plan.xy, plan.heading)
    k = np.clip(np.searchsorted(plan.t, t, side="right") - 1, 0, len(angle) - 1)
    return angle[k]


def plan_positions(plan: Plan, t: np.ndarray) -> np.ndarray:
    """(n, 2) planned positions at times ``t`` (linear between stages)."""
    return np.column_stack(
        [np.interp(t, plan.t, plan.xy[:, 0]), np.interp(t, plan.t, plan.xy[:, 1])]
    )


PROJECTION_WINDOW = 12.0  # m, each sample's closest point is searched this far from its hint


def corner_offsets(
    path: ReferencePath, xy: np.ndarray, course: np.ndarray, car: CarGeometry, s_hint: np.ndarray
) -> np.ndarray:
    """(n,) the largest |lateral offset| of the footprint's four corners from ``path``, m.
    ``s_hint`` (n,) m: each sample's expected arc length (the plan's s0 + sigma there)."""
    s, lateral = path.project(xy, s_hint=s_hint, window=PROJECTION_WINDOW)
    return footprint_offsets(lateral, course - path.heading_at(s), car)


def footprint_offsets(lateral, relative_heading, car: CarGeometry) -> np.ndarray:
    """The farthest corner's |offset| from the path, m: the centre's ``lateral`` offset (m)
    plus the half extent across the path of the footprint turned by ``relative_heading`` (rad)
    from the path's tangent (arrays broadcast)."""
    across = np.abs(car.half_length * np.sin(relative_heading)) + car.half_width * np.abs(
        np.cos(relative_heading)
    )
    return np.abs(lateral) + across


def check_plan(
    plan: Plan,
    path: ReferencePath,
    half_width: float,
    obstacles: tuple[CircleObstacle, ...],
    car: CarGeometry,
    margin: float = 0.0,
    spacing: float = CHECK_SPACING,
) -> PlanCheck:
    """The check of the module docstring; obstacles are given at their t = 0 (the run's start)
    and moved to each sampled time of the plan."""
    if not (np.all(np.isfinite(plan.xy)) and np.all(np.isfinite(plan.t))):
        return PlanCheck(False, "the plan is not finite", -np.inf, np.inf)
    t = sample_times(plan, spacing)
    xy = plan_positions(plan, t)
    course = course_angles(plan, t)
    hints = plan.s0 + np.interp(t, plan.t, plan.sigma)
    offsets = corner_offsets(path, xy, course, car, s_hint=hints)
    worst_offset = float(offsets.max())
    clearance, reason = np.inf, ""
    for index, obstacle in enumerate(obstacles, start=1):
        gaps = footprint_clearance(
            xy, course, car.half_length, car.half_width, obstacle.centre_at(t), obstacle.radius
        )
        clearance = min(clearance, float(gaps.min()))
        reason = reason or _obstacle_reason(index, t, gaps, margin)
    reason = reason or _road_reason(t, offsets, half_width, margin)
    return PlanCheck(not reason, reason, clearance, worst_offset)


def _obstacle_reason(index: int, t: np.ndarray, gaps: np.ndarray, margin: float) -> str:
    """Why the footprint's clearances (n,) m to obstacle ``index`` at times ``t`` fail, or "":
    at least ``margin``, or no less than at the first sample; a plan that starts with the
    footprint inside the obstacle must also end clear of it (module docstring)."""
    k = int(np.argmin(gaps))
    kept = min(margin, float(gaps[0]))  # the margin, or what the start has
    if gaps[k] < kept:
        if gaps[k] < 0:
            return f"obstacle {index} at t = {t[k]:.2f} s: footprint {-gaps[k]:.2f} m inside"
        return f"obstacle {index} at t = {t[k]:.2f} s: {gaps[k]:.2f} m from the footprint, less than the margin {kept:.2f} m"
    if gaps[0] < 0 and gaps[-1] < 0:
        return (
            f"obstacle {index}: the footprint starts {-gaps[0]:.2f} m inside and does not get clear"
        )
    return ""


def _road_reason(t: np.ndarray, offsets: np.ndarray, half_width: float, margin: float) -> str:
    """Why the footprint's corner offsets (n,) m at times ``t`` fail the road's edge, or "":
    within ``half_width`` - ``margin``, or no farther out than the first sample; a plan that
    starts beyond the edge must also end on the road (module docstring)."""
    start, worst = float(offsets[0]), float(offsets.max())
    edge = max(half_width - margin, start)
    if worst > edge:
        k = int(np.argmax(offsets))
        return f"off the road at t = {t[k]:.2f} s: corner {worst:.2f} m from the path (half width {half_width:.2f} m, kept within {edge:.2f} m)"
    if start > half_width and offsets[-1] > half_width:
        return f"off the road: starts with a corner {start:.2f} m from the path, beyond the edge ({half_width:.2f} m), and ends {offsets[-1]:.2f} m out: it does not come back"
    return ""
