"""Emergency plans that steer as well as brake (beyond the paper).

When no plan passes the check (:mod:`nearlimit.guard`), braking straight along the last safe
plan or the reference may still run into an obstacle that moves (an oncoming car) or that the
car can no longer stop short of. The candidates here brake while moving sideways, within the
friction ellipse of paper eq. (11e): a lateral offset change d (m) follows a half-cosine in
arc length over L = pi sqrt(|d| / (2 kappa)), whose peak curvature kappa = a_y / v0^2 gives
the lateral acceleration a_y = ``share`` beta at the start speed v0 (less as the car slows;
kappa at most the steering limit's; in arc length, not in time, so that the path stays one
a car can steer at any speed); while it lasts the braking takes
what the ellipse leaves, alpha sqrt(1 - share^2), and the hardest braking after it
(:func:`nearlimit.fallback.grip_braking`). The guard keeps the candidate that passes the check,
or the one that stays farthest from contact.

Offsets are measured along the request's reference fit, positive to the left.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from nearlimit.car import CarGeometry
from nearlimit.fallback import grip_braking, plan_along_reference
from nearlimit.plan_check import stage_courses
from nearlimit.planning import DI, Plan, PlanRequest

LATERAL_SHARES = (0.5, 0.8)  # shares of the ellipse's lateral semi-axis the swerves use
TARGET_OFFSETS = 7  # lateral targets spread across the road


def reference_frame(request: PlanRequest, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (n, 2) m and unit left normals (n, 2) of the request's reference fit at the arc
    lengths ``sigma`` (n,) m."""
    px, py, dx, dy = request.reference_with_tangent(sigma)
    norm = np.maximum(np.hypot(dx, dy), 1e-9)
    return np.column_stack([px, py]), np.column_stack([-dy / norm, dx / norm])


def start_offset(request: PlanRequest) -> float:
    """m, the start state's lateral offset from the reference fit at sigma = 0."""
    point, normal = reference_frame(request, np.zeros(1))
    return float((request.state[[DI.X, DI.Y]] - point[0]) @ normal[0])


def swerve_curvature(speed: float, lateral_accel: float, car: CarGeometry) -> float:
    """1/m, the peak curvature of a swerve: a_y / v^2 at ``speed`` m/s and ``lateral_accel``
    m/s^2, at most the steering limit's :attr:`CarGeometry.max_curvature`."""
    return min(lateral_accel / max(speed, 1e-3) ** 2, car.max_curvature)


def swerve_length(change: float, curvature: float) -> float:
    """m, the arc length L = pi sqrt(|change| / (2 kappa)) over which a half-cosine offset
    change of ``change`` m peaks at the curvature ``curvature`` (1/m, > 0):
    |change| pi^2 / (2 L^2) = kappa."""
    return float(np.pi * np.sqrt(abs(change) / (2.0 * curvature)))


def half_cosine(sigma: np.ndarray, start: float, target: float, length: float) -> np.ndarray:
    """(n,) m: the offset moving from ``start`` to ``target`` along a half-cosine over the
    first ``length`` m of ``sigma`` (n,) m, held at ``target`` afterwards."""
    if length <= 0.0:
        return np.full_like(sigma, target, dtype=float)
    phase = np.clip(sigma / length, 0.0, 1.0)
    return start + (target - start) * 0.5 * (1.0 - np.cos(np.pi * phase))


def swing_out(curvature: float, car: CarGeometry) -> float:
    """m, how far the body's ends may swing beyond the centre's offset as a half-cosine swerve
    of peak ``curvature`` (1/m) settles: half_length^2 kappa, twice the first-order largest
    d + half_length sin(theta) near the swerve's end (half_length^2 kappa / 2), because the
    plan check turns the footprint to the course of each 0.2 s chord, which lags the tangent
    (measured: 7 mm beyond the first-order bound at 20 m/s)."""
    return car.half_length**2 * curvature


def swerving_brakes(
    request: PlanRequest, half_width: float, car: CarGeometry, margin: float
) -> list[Plan]:
    """Candidate emergency plans (module docstring): for each lateral share and each target
    offset within the road of ``half_width`` m (the footprint ``margin`` m inside its edges),
    braking along the reference fit while the offset moves from the start's to the target."""
    start = start_offset(request)
    plans = []
    for share in LATERAL_SHARES:
        curvature = swerve_curvature(request.v0, share * request.envelope.beta, car)
        reach = half_width - margin - car.half_width - swing_out(curvature, car)
        if not np.isfinite(reach) or reach <= 0.0:
            continue
        for target in np.linspace(-reach, reach, TARGET_OFFSETS):
            length = swerve_length(target - start, curvature)
            sigma, speed = grip_braking(request, share, length)
            points, normals = reference_frame(request, sigma)
            offset = half_cosine(sigma, start, float(target), length)
            plan = plan_along_reference(
                request,
                sigma,
                speed,
                np.diff(speed) / request.step,
                "emergency",
                "emergency",
                f"emergency swerve to {target:+.1f} m at {share:.0%} of the lateral grip",
            )
            xy = points + offset[:, None] * normals
            plans.append(replace(plan, xy=xy, heading=_course(xy, plan.heading), emergency=True))
    return plans


def _course(xy: np.ndarray, path_heading: np.ndarray) -> np.ndarray:
    """(K+1,) rad: the direction of motion between the positions ``xy`` (K+1, 2), the path's
    heading where the plan stands still (less than 1 cm between stages); the last stage keeps
    the one before it."""
    course = stage_courses(xy, path_heading)
    return np.unwrap(np.concatenate([course, course[-1:]]))
