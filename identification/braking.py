"""Braking while turning: two polygon rows that keep the envelope inside the car's g-g-v.

The samples of :mod:`identification.sampling` hold the body still while the inputs act, so a
sample records the forces of a state the car passes through, not one it can hold: braking
while turning, the rear tires (34 % of the brake torque, the lighter axle under braking)
saturate first and the car yaws away. The paper's shapes fitted to those samples reach
beyond what the car holds there: at 20 m/s the identified envelope allows 1.28 times the
car's quasi-steady acceleration along 150 deg (braking, turning), and 1.06 times its
straight braking (the car's g-g-v diagram, :mod:`limit.ggv`, computed from the plant's own
steady states).

:func:`fit_braking_rows` adds the pair of rows ``-c u_x +- u_y <= d`` (c > 0: they bound
braking only) with the largest area that keeps the envelope's braking half (u_x < 0) inside
the diagram at every speed of :func:`containment_speeds`: for a slope c, d is the largest
value that puts the rows inside the diagram wherever the envelope without them is outside;
c is chosen on a grid, then refined, for the largest area summed over those speeds.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.optimize import minimize_scalar

from limit.ggv import GGVDiagram
from nearlimit.envelope import AccelerationEnvelope

LOWEST_SPEED = 10.0  # m/s; below, the car's pure lateral limit is under beta (the g-g-v at 5
# m/s: 5.5 m/s^2 across, the steering lock at R = 4.5 m; at 7.5 m/s 2 % under beta), which
# braking rows cannot mend without cutting the lateral at every speed
DIRECTIONS = np.linspace(-np.pi, np.pi, 1441)[:-1]  # rad, the rays containment is checked on
_SLOPES = np.linspace(0.05, 6.0, 120)  # the grid of c searched before refining


def containment_speeds(ggv: GGVDiagram, top_speed: float) -> np.ndarray:
    """The speeds (n,) m/s the rows are fitted on: the diagram's grid speeds from
    :data:`LOWEST_SPEED` to ``top_speed`` and the midpoints between them (the diagram is
    linear in speed between its grid speeds, the envelope's bounds are not)."""
    grid = np.asarray(ggv.speeds)
    grid = grid[(grid >= LOWEST_SPEED) & (grid <= top_speed)]
    if len(grid) == 0:
        raise ValueError(
            f"the g-g-v diagram has no speed between {LOWEST_SPEED} and {top_speed} m/s"
        )
    return np.sort(np.concatenate([grid, 0.5 * (grid[1:] + grid[:-1])]))


def _row_denominator(slope: float, directions: np.ndarray) -> np.ndarray:
    """-c cos(theta) + |sin(theta)| along ``directions``: the rows' radius is d over it."""
    return -slope * np.cos(directions) + np.abs(np.sin(directions))


def outside_points(
    envelope: AccelerationEnvelope, ggv: GGVDiagram, speeds: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Where the envelope's braking half is outside ``ggv`` over ``speeds``: the directions
    (n,) rad of those (speed, direction) points among :data:`DIRECTIONS` and the car's radius
    (n,) m/s^2 there (it does not depend on the rows' slope, so a fit finds it once)."""
    braking = np.cos(DIRECTIONS) < 0
    directions, car_radii = [], []
    for v in speeds:
        car = ggv.radius_along(float(v), DIRECTIONS)
        outside = braking & (envelope.radius_along(float(v), DIRECTIONS) > car)
        directions.append(DIRECTIONS[outside])
        car_radii.append(car[outside])
    return np.concatenate(directions), np.concatenate(car_radii)


def largest_rhs(outside: tuple[np.ndarray, np.ndarray], slope: float) -> float:
    """The largest d (m/s^2) for which the rows ``-slope u_x +- u_y <= d`` pass inside the car
    at every point of ``outside`` (:func:`outside_points`; inf when there is none)."""
    directions, car_radii = outside
    if directions.size == 0:
        return np.inf
    return float(np.min(car_radii * _row_denominator(slope, directions)))


def with_braking_rows(
    envelope: AccelerationEnvelope, slope: float, rhs: float
) -> AccelerationEnvelope:
    """``envelope`` with the rows ``-slope u_x +- u_y <= rhs`` added to its polygon."""
    return replace(
        envelope,
        polygon_a=(*envelope.polygon_a, (-slope, 1.0), (-slope, -1.0)),
        polygon_b=(*envelope.polygon_b, rhs, rhs),
    )


def _area(envelope: AccelerationEnvelope, speeds: np.ndarray) -> float:
    """The envelope's area (m^2/s^4) summed over ``speeds``."""
    step = 2 * np.pi / len(DIRECTIONS)
    return sum(
        0.5 * step * float(np.sum(envelope.radius_along(v, DIRECTIONS) ** 2)) for v in speeds
    )


def fit_braking_rows(
    envelope: AccelerationEnvelope, ggv: GGVDiagram, top_speed: float
) -> AccelerationEnvelope:
    """``envelope`` with the braking rows of the module docstring fitted inside ``ggv`` (the
    car's diagram at the envelope's mu) up to ``top_speed`` (m/s); unchanged when its braking
    half is inside already. Metadata ``braking_rows`` records which, and the fit (a new
    metadata dict: ``envelope``'s own is left as it is)."""
    if not np.isclose(ggv.mu, envelope.mu_ref):
        raise ValueError(
            f"the g-g-v diagram is at mu = {ggv.mu}, the envelope at mu = {envelope.mu_ref}"
        )
    speeds = containment_speeds(ggv, top_speed)
    outside = outside_points(envelope, ggv, speeds)

    def area(slope: float) -> float:
        rhs = largest_rhs(outside, slope)
        return 0.0 if rhs <= 0 else _area(with_braking_rows(envelope, slope, rhs), speeds)

    if outside[0].size == 0:
        return replace(envelope, metadata={**envelope.metadata, "braking_rows": {"added": False}})
    best = int(np.argmax([area(float(c)) for c in _SLOPES]))
    low, high = _SLOPES[max(best - 1, 0)], _SLOPES[min(best + 1, len(_SLOPES) - 1)]
    refined = minimize_scalar(lambda c: -area(c), bounds=(low, high), method="bounded")
    slope = float(refined.x)
    rhs = largest_rhs(outside, slope)
    fitted = with_braking_rows(envelope, slope, rhs)
    record = {
        "added": True,
        "slope": slope,
        "rhs_mps2": rhs,
        "ggv_fingerprint": ggv.fingerprint(),
        "speeds_mps": [float(v) for v in speeds],
        "area_kept": _area(fitted, speeds) / _area(envelope, speeds),
    }
    return replace(fitted, metadata={**envelope.metadata, "braking_rows": record})
