"""Plans that keep the MPC's plan while it is safe, then brake (beyond the paper).

A plan that fails the check only late in its horizon (an obstacle entering its far end, a
real-time SQP that has not yet moved the end of its plan clear) is still good for the 0.1 s
the car drives of it before the next replanning, provided the car can stop safely from
where the plan leaves it. :func:`braking_tail` builds that plan: the MPC's plan up to a
switch stage j, then the hardest braking the friction ellipse leaves
(:func:`nearlimit.fallback.grip_braking`) along the MPC's own positions from stage j on,
continued straight past their end. The safety guard checks it over the whole horizon like any
plan, and drives it when no full plan passes (the fail-safe trajectories of Pek and Althoff,
2018, with the MPC's plan as the intended motion).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from nearlimit.fallback import grip_braking
from nearlimit.planning import Plan, PlanRequest


def travelled(plan: Plan) -> np.ndarray:
    """(K+1,) m travelled along the plan's positions up to each stage."""
    step = np.diff(plan.xy, axis=0)
    return np.concatenate([[0.0], np.cumsum(np.hypot(step[:, 0], step[:, 1]))])


def along(plan: Plan, distance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (n, 2) and course angles (n,) at ``distance`` (n,) m along ``plan``'s
    positions from its first, continued straight past its end."""
    step = np.diff(plan.xy, axis=0)
    cumulative = travelled(plan)
    length = np.diff(cumulative)
    heading = np.where(length > 1e-6, np.arctan2(step[:, 1], step[:, 0]), plan.heading[:-1])
    inside = np.minimum(distance, cumulative[-1])
    xy = np.column_stack(
        [np.interp(inside, cumulative, plan.xy[:, 0]), np.interp(inside, cumulative, plan.xy[:, 1])]
    )
    k = np.clip(np.searchsorted(cumulative, inside, side="right") - 1, 0, len(heading) - 1)
    beyond = (distance - inside)[:, None]
    course = heading[k]
    return xy + beyond * np.column_stack([np.cos(course), np.sin(course)]), course


def braking_tail(plan: Plan, switch: int, request: PlanRequest) -> Plan:
    """``plan`` (K+1 stages) kept up to stage ``switch`` (1 <= switch < K), then braking from
    its speed there along its positions (module docstring); the states and controls of the
    stages after the switch are the plan's own, to be read only before it."""
    steps = len(plan.t) - 1 - switch
    sigma, speed = grip_braking(
        request, start=(float(plan.sigma[switch]), float(plan.speed[switch])), steps=steps
    )
    xy, course = along(plan, travelled(plan)[switch] + (sigma - sigma[0]))
    accel = np.concatenate([plan.accel[:switch], np.diff(speed) / request.step])
    return replace(
        plan,
        xy=np.concatenate([plan.xy[:switch], xy]),
        heading=np.concatenate([plan.heading[:switch], course]),
        speed=np.concatenate([plan.speed[:switch], speed]),
        accel=accel,
        sigma=np.concatenate([plan.sigma[:switch], sigma]),
        message=f"braking from t = {plan.t[switch]:.2f} s (the plan failed the check after it)",
        braking_from=float(plan.t[switch]),
    )
