"""Which obstacle each planning stage sees, and with which parabola (shared by the planners).

The bounding parabolas are unbounded: around a curve, an obstacle's parabola covers the
inside of the curve and the straight that leads into it, so applied to every stage it
blocks the road far from the obstacle (measured on paper-obstacles: every planner left
the road 40 m before the first half circle). Each stage sees only the obstacles within
``window`` m of its predicted position along the path, with the parabola's axis turned to
the reference's tangent there (the paper's "a different parabola for each time step").
"""

from __future__ import annotations

import numpy as np

from nearlimit.obstacles import turned
from nearlimit.planning import PlanRequest

INACTIVE_PARABOLA = (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # p = -1: no slack can feel it


def obstacle_mask(request: PlanRequest, sigma: np.ndarray, slots: int, window: float) -> np.ndarray:
    """(K, slots): 1 where the predicted sigma of state k + 1 (sigma is (K+1,), m) is within
    ``window`` m of obstacle j's sigma, else 0 (and 0 for unused slots)."""
    mask = np.zeros((len(sigma) - 1, slots))
    for j, obstacle_sigma in enumerate(request.obstacle_sigma[:slots]):
        mask[:, j] = np.abs(sigma[1:] - obstacle_sigma) <= window
    return mask


def stage_parabolas(
    request: PlanRequest, sigma: np.ndarray | None, slots: int, window: float = np.inf
) -> tuple[np.ndarray, np.ndarray]:
    """Parabola coefficients (K, slots, 6) and mask (K, slots) for the states k = 1..K.

    With ``sigma`` None, every stage sees every obstacle as given; otherwise see the module
    docstring. Obstacles beyond ``slots`` are left out (nearest first, as in the request).
    """
    steps = request.steps
    coefficients = np.tile(np.array(INACTIVE_PARABOLA), (steps, slots, 1))
    obstacles = request.obstacles[:slots]
    if sigma is None:
        mask = np.ones((steps, slots))
        for j, o in enumerate(obstacles):
            coefficients[:, j] = o.coefficients
        return coefficients, mask
    mask = obstacle_mask(request, sigma, slots, window)
    heading = np.arctan2(request.ref_y(sigma[1:], 1), request.ref_x(sigma[1:], 1))
    for j, o in enumerate(obstacles):
        for k in range(steps):
            coefficients[k, j] = turned(o, heading[k]).coefficients
    return coefficients, mask
