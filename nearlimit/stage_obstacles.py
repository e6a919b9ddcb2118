"""Which obstacle each planning stage sees, and with which parabola (shared by the planners).

The bounding parabolas are unbounded: around a curve, an obstacle's parabola covers the
inside of the curve and the straight that leads into it, so applied to every stage it
blocks the road far from the obstacle (measured on paper-obstacles: every planner left
the road 40 m before the first half circle). Each stage sees only the obstacles within
``window`` m of its predicted position along the path, with the parabola's axis turned to
the reference's tangent midway between the stage and the obstacle (the paper's "a different
parabola for each time step"): on an arc that is the chord's direction, so the path at the
stage sits across the axis where the obstacle's own path point does, as on a straight. (The
stage's own tangent, used before, turned the parabola of an obstacle 10 m ahead in a curve
over the car's own position: a car stopped in front of it stayed stopped, docs/design.md
pitfall 30.) A stage predicted past the obstacle sees its parabola at the width it had
before it was opened for the approach (:meth:`nearlimit.obstacles.Parabola.exit_side`).
A moving obstacle is seen at each stage where it is predicted to be at that stage's time
(:meth:`nearlimit.obstacles.CircleObstacle.centre_at`).
"""

from __future__ import annotations

import numpy as np

from nearlimit.obstacles import moved
from nearlimit.planning import PlanRequest

INACTIVE_PARABOLA = (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # p = -1: no slack can feel it
BEND_TURN_LIMIT = 0.5  # rad: beyond the fixed window, a stage sees an obstacle only while the
# path between them turns by less than this (docs/design.md pitfall 46)


def stage_centres(request: PlanRequest, slots: int) -> list[np.ndarray | None]:
    """Per obstacle slot: its predicted centres (K, 2) m at the times of the states k = 1..K
    when it moves, None when it stands still."""
    times = request.time + request.step * np.arange(1, request.steps + 1)
    circles = request.obstacle_circles[:slots]
    centres = [c.centre_at(times) if c.moving else None for c in circles]
    return centres + [None] * (len(request.obstacles[:slots]) - len(centres))


def stage_obstacle_sigma(
    request: PlanRequest, slots: int, centres: list[np.ndarray | None] | None = None
) -> np.ndarray:
    """(K, slots) each obstacle's arc length relative to s0 at the time of each state k = 1..K
    (m): where it stands, moved along the path tangent at it by its predicted displacement.
    ``centres`` is :func:`stage_centres` of the request when the caller has it already."""
    sigma = np.full((request.steps, slots), np.inf)
    centres = stage_centres(request, slots) if centres is None else centres
    for j, obstacle_sigma in enumerate(request.obstacle_sigma[:slots]):
        sigma[:, j] = obstacle_sigma
        if centres[j] is not None:
            parabola = request.obstacles[j]
            tangent = np.array([np.cos(parabola.axis_heading), np.sin(parabola.axis_heading)])
            sigma[:, j] += (centres[j] - np.asarray(parabola.centre)) @ tangent
    return sigma


def obstacle_windows(request: PlanRequest, slots: int, window: float) -> np.ndarray:
    """(slots,) m: how far along the path each obstacle is seen, at least ``window``: as far
    as its parabola asks anything of the car (where its boundary crosses the obstacle's
    centre line, plus the grown shape's half length), so a wide parabola (a fast car's, see
    :func:`nearlimit.swerve.swerve_parabola`) is seen from where the swerve must start."""
    reach = [
        np.sqrt(p.vertex_offset / max(p.width_coefficient, 1e-9)) + p.half_length
        for p in request.obstacles[:slots]
    ]
    return np.maximum(window, np.array(reach + [0.0] * (slots - len(reach))))


def obstacle_mask(
    request: PlanRequest,
    sigma: np.ndarray,
    slots: int,
    window: float,
    obstacle_sigma: np.ndarray | None = None,
) -> np.ndarray:
    """(K, slots): 1 where the predicted sigma of state k + 1 (sigma is (K+1,), m) is within
    the obstacle's window (:func:`obstacle_windows`) of obstacle j's sigma at that time, else
    0 (and 0 for unused slots). Beyond ``window`` m the stage sees the obstacle only while the
    reference turns by less than ``BEND_TURN_LIMIT`` between them: the parabola, one quadratic
    in the plane turned midway, holds the obstacle's passing side on a straight or an arc but
    not across the entry to a bend, where it put the obstacle metres across the path from the
    stage (docs/design.md pitfall 46). ``obstacle_sigma`` is :func:`stage_obstacle_sigma` of
    the request when the caller has it already."""
    if obstacle_sigma is None:
        obstacle_sigma = stage_obstacle_sigma(request, slots)
    distance = np.abs(sigma[1:, None] - obstacle_sigma)
    seen = distance <= obstacle_windows(request, slots, window)[None, :]
    turn = _reference_heading(request, obstacle_sigma) - _reference_heading(
        request, sigma[1:, None]
    )
    turn = np.abs(np.mod(turn + np.pi, 2 * np.pi) - np.pi)
    return (seen & ((distance <= window) | (turn <= BEND_TURN_LIMIT))).astype(float)


def _reference_heading(request: PlanRequest, sigma: np.ndarray) -> np.ndarray:
    """The reference's tangent heading (same shape as ``sigma``) at arc lengths sigma (m),
    held at the fit window's ends beyond them (the fit's extrapolation can turn anywhere)."""
    lo, hi = request.fit_window
    inside = np.clip(sigma, lo, hi)
    return np.arctan2(request.ref_y(inside, 1), request.ref_x(inside, 1))


def stage_parabolas(
    request: PlanRequest, sigma: np.ndarray | None, slots: int, window: float = np.inf
) -> tuple[np.ndarray, np.ndarray]:
    """Parabola coefficients (K, slots, 6) and mask (K, slots) for the states k = 1..K.

    With ``sigma`` None, every stage sees every obstacle as given; otherwise see the module
    docstring. A moving obstacle's parabola at stage k is centred on its predicted position
    at that stage's time. Obstacles beyond ``slots`` are left out (nearest first, as in the
    request).
    """
    steps = request.steps
    coefficients = np.tile(np.array(INACTIVE_PARABOLA), (steps, slots, 1))
    obstacles = request.obstacles[:slots]
    if sigma is None:
        mask = np.ones((steps, slots))
        for j, o in enumerate(obstacles):
            coefficients[:, j] = o.coefficients
        return coefficients, mask
    centres = stage_centres(request, slots)
    obstacle_sigma = stage_obstacle_sigma(request, slots, centres)
    mask = obstacle_mask(request, sigma, slots, window, obstacle_sigma)
    midway = 0.5 * (sigma[1:, None] + obstacle_sigma)
    past = sigma[1:, None] > obstacle_sigma
    for j, o in enumerate(obstacles):
        heading = np.arctan2(request.ref_y(midway[:, j], 1), request.ref_x(midway[:, j], 1))
        approach, exit_side = o, o.exit_side()
        for k in range(steps):
            centre = o.centre if centres[j] is None else centres[j][k]
            shape = exit_side if past[k, j] else approach
            coefficients[k, j] = moved(shape, centre, heading[k]).coefficients
    return coefficients, mask
