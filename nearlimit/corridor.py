"""The road as per-stage corridor half-planes, shared by the MPC planners (beyond the paper).

The road is the band within ``half_width`` m of the reference path (scenario key
``half_width``); the car's centre of gravity must stay ``inset`` m further in, the car's half
width plus a margin, so that its footprint stays on the road while its heading follows the
path. For each stage k the planner linearizes the band about the reference point at the
stage's predicted arc length sigma_k (from its warm start or first guess): with r_k the point
of the reference fit p_X, p_Y there and n_k its unit left normal,

    n_k . r_k - (half_width - inset)  <=  n_k . p_k  <=  n_k . r_k + (half_width - inset)

two half-planes parallel to the tangent, exact on a straight, and on a curve of radius R
within sigma_err^2 / (2 R) of the band for a predicted arc length off by sigma_err. The
planners keep the constraint soft (a slack with the obstacles' weight, ``MpcWeights.road``)
so that a car already near the edge still gets a plan back; the safety guard
(:mod:`nearlimit.guard`) rejects any plan whose footprint still leaves the road.
"""

from __future__ import annotations

import numpy as np

from nearlimit.planning import PlanRequest

UNBOUNDED = 1e4  # m, the corridor's half width on a road without edges
ROAD_MARGIN = 0.3  # m, the centre of gravity keeps this beyond the car's half width


def corridor_inset(car_half_width: float, margin: float = ROAD_MARGIN) -> float:
    """m, how far inside the road's edges the centre of gravity of a car ``car_half_width`` m
    wide on either side is kept."""
    return car_half_width + margin


def project_on_reference(
    request: PlanRequest, sigma: np.ndarray, xy: np.ndarray, iterations: int = 3
) -> np.ndarray:
    """(K,) m: the arc lengths of the reference fit's points closest to ``xy`` (K, 2) m,
    by Gauss-Newton steps from ``sigma`` (K,) m (the fit is smooth: three steps leave less
    than a millimetre on the paper's path)."""
    sigma = np.asarray(sigma, dtype=float).copy()
    lo, hi = request.fit_window
    for _ in range(iterations):
        px, py, dx, dy = request.reference_with_tangent(sigma)
        step = ((xy[:, 0] - px) * dx + (xy[:, 1] - py) * dy) / np.maximum(dx * dx + dy * dy, 1e-9)
        sigma = np.clip(sigma + step, lo, hi)
    return sigma


def road_corridor(
    request: PlanRequest, sigma: np.ndarray, inset: float, xy: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per stage k = 1..K: unit normals (K, 2), lower (K,) and upper (K,) bounds on n_k . p_k
    (m). ``sigma`` (K,) m is each stage's predicted arc length from s0; with the predicted
    positions ``xy`` (K, 2) m the corridor is linearized at their closest reference points
    instead (:func:`project_on_reference`): a guess whose speed differs from the plan's puts
    its arc lengths metres off, and a tangent taken metres off in a tight turn cuts the road."""
    sigma = np.asarray(sigma, dtype=float)
    if xy is not None:
        sigma = project_on_reference(request, sigma, np.asarray(xy, dtype=float))
    px, py, dx, dy = request.reference_with_tangent(sigma)
    norm = np.maximum(np.hypot(dx, dy), 1e-9)
    normals = np.column_stack([-dy / norm, dx / norm])
    centre = normals[:, 0] * px + normals[:, 1] * py
    half = request.road_half_width - inset
    half = UNBOUNDED if not np.isfinite(half) else max(half, 0.0)
    return normals, centre - half, centre + half
