"""The passing line: where each stage's tracking reference sits beside an obstacle (beyond the
paper; docs/design.md pitfall 49).

Eq. (13) pulls every stage toward the reference path, p(sigma_k), with w_X = w_Y = 10. Beside
an obstacle the parabola of eq. (14d) pushes it out, so passing costs w (eta_v)^2 per stage
while the car is out there: 10 (2.7 m)^2 = 73 for a typical vertex offset, more than the
speed term charges for driving 8 m/s below the target ((8 m/s)^2 = 64). Behind an obstacle
moving along the path the real-time planners chose to follow it, at its speed, rather than
pass (random-moving:43 at mu 0.7: 8 s at 5 m/s behind a mover doing 5 m/s, where the
CommonRoad reactive planner overtook at 15 m/s).

The passing line moves each stage's tracking reference along the path's normal to where that
stage's own parabolas (:func:`nearlimit.stage_obstacles.stage_parabolas`, moved to the
obstacle's predicted position and opened to the swerve) leave it free, plus
``PASSING_MARGIN``: the stage is asked to be where the constraint lets it be, and passing
costs nothing in eq. (13). Far from every obstacle the offset is 0 and the cost is the
paper's. The parabolas and the corridor stay as they are: the passing line changes what the
plan prefers, not what it may do.
"""

from __future__ import annotations

import numpy as np

from nearlimit.planning import PlanRequest

PASSING_MARGIN = 0.2  # m past the parabola's edge, along the path's normal
EDGE_ROOM = 0.5  # m the passing line keeps inside the corridor's bounds: at the guard's
# heading tolerance (0.15 rad) the front corners reach 0.34 m beyond the centre of gravity


def edge_distance(
    coefficients: np.ndarray, points: np.ndarray, normals: np.ndarray, side: np.ndarray
) -> np.ndarray:
    """(K, slots) m: how far from ``points`` (K, 2) along ``side`` (slots,) +-1 times the
    ``normals`` (K, 2) the parabolas ``coefficients`` (K, slots, 6) reach their edge p = 0;
    0 where the point is free already (p <= 0), inf where the line never leaves the parabola.

    Along q(t) = r + t side n, p(q(t)) = A t^2 + B t + C with C = p(r) > 0 (inside): the
    distance is the smallest root t > 0."""
    c0, c1, c2, c3, c4, c5 = np.moveaxis(np.asarray(coefficients, dtype=float), -1, 0)
    rx, ry = points[:, 0, None], points[:, 1, None]
    nx, ny = side * normals[:, 0, None], side * normals[:, 1, None]
    quad = c3 * nx * nx + c4 * nx * ny + c5 * ny * ny
    linear = c1 * nx + c2 * ny + 2 * c3 * rx * nx + c4 * (rx * ny + ry * nx) + 2 * c5 * ry * ny
    inside = c0 + c1 * rx + c2 * ry + c3 * rx * rx + c4 * rx * ry + c5 * ry * ry
    flat = np.abs(quad) < 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.sqrt(np.maximum(linear**2 - 4 * quad * inside, 0.0))
        candidates = np.stack([(-linear - root) / (2 * quad), (-linear + root) / (2 * quad)])
        candidates = np.where(candidates > 0.0, candidates, np.inf)
        curved = np.where(linear**2 >= 4 * quad * inside, candidates.min(axis=0), np.inf)
        straight = np.where(linear < 0.0, -inside / linear, np.inf)
    distance = np.where(flat, straight, curved)
    return np.where(inside <= 0.0, 0.0, distance)


def passing_offsets(
    coefficients: np.ndarray,
    mask: np.ndarray,
    sides: np.ndarray,
    points: np.ndarray,
    normals: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
) -> np.ndarray:
    """(K,) m: each stage's passing-line offset along its normal (left positive), from its
    parabolas ``coefficients`` (K, slots, 6) where ``mask`` (K, slots) is 1, the slots'
    passing ``sides`` (slots,) (+1 left, -1 right), the stage's reference points ``points``
    (K, 2) and unit left normals ``normals`` (K, 2), within the corridor's bounds on n . p,
    ``lower`` and ``upper`` (K,) m (:func:`nearlimit.corridor.road_corridor`).

    Per stage: the farthest edge of the parabolas it sees on each side (plus
    ``PASSING_MARGIN`` where there is one); 0 where no parabola covers the reference point,
    and where parabolas on both sides do (the constraints alone settle between them); never
    closer than ``EDGE_ROOM`` to the corridor's bounds (nor across the path because of them)."""
    steps = len(points)
    if coefficients.shape[1] == 0:
        return np.zeros(steps)
    sides = np.asarray(sides, dtype=float)
    distance = edge_distance(coefficients, points, normals, sides)
    seen = (np.asarray(mask) > 0.5) & np.isfinite(distance) & (distance > 0.0)
    reach = np.where(seen, distance + PASSING_MARGIN, 0.0)
    left = np.max(np.where(sides > 0, reach, 0.0), axis=1)
    right = np.max(np.where(sides < 0, reach, 0.0), axis=1)
    offset = np.where((left > 0.0) & (right > 0.0), 0.0, left - right)
    across = np.sum(normals * points, axis=1)
    low = np.minimum(lower + EDGE_ROOM - across, 0.0)
    high = np.maximum(upper - EDGE_ROOM - across, 0.0)
    return np.clip(offset, low, high)


def request_offsets(
    request: PlanRequest,
    coefficients: np.ndarray,
    mask: np.ndarray,
    sigma: np.ndarray,
    normals: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
) -> np.ndarray:
    """(K,) m: :func:`passing_offsets` of ``request``'s stages at the arc lengths ``sigma``
    (K,) m, their reference points p(sigma_k), the stages' parabolas ``coefficients``
    (K, slots, 6) and ``mask`` (K, slots) and the corridor (``normals`` (K, 2), ``lower``,
    ``upper`` (K,)); each slot on its obstacle's side (slots beyond the request's obstacles
    hold inactive parabolas). Zeros when the request has no passing line or no obstacle."""
    if not request.passing_line or not request.obstacles:
        return np.zeros(len(sigma))
    sides = np.ones(coefficients.shape[1])
    sides[: len(request.obstacles)] = [o.side for o in request.obstacles[: len(sides)]]
    points = np.column_stack(request.reference(sigma))
    return passing_offsets(coefficients, mask, sides, points, normals, lower, upper)
