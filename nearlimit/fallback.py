"""What a planner returns when its solve fails: the previous plan shifted, or a braking plan.

Both planners use these, so the closed loop sees the same fallback behaviour whatever
the solver (issue contract: a failure never raises inside a closed loop).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from nearlimit.planning import Plan, PlanRequest

MIN_REMAINING = 1.0  # s, a previous plan with less horizon left than this is not reused


def shift_plan(plan: Plan, request: PlanRequest, status: str, message: str) -> Plan | None:
    """The previous plan resampled from ``request.time`` on, its last state held; None when
    less than MIN_REMAINING seconds of it remain. sigma is re-expressed from the new s0."""
    remaining = plan.t[-1] - request.time
    if remaining < MIN_REMAINING:
        return None
    t = request.time + request.step * np.arange(request.steps + 1)
    tc = np.clip(t, plan.t[0], plan.t[-1])
    xy = np.column_stack(
        [np.interp(tc, plan.t, plan.xy[:, 0]), np.interp(tc, plan.t, plan.xy[:, 1])]
    )
    speed = np.interp(tc, plan.t, plan.speed)
    heading = np.interp(tc, plan.t, plan.heading)
    k = np.clip(np.searchsorted(plan.t, tc[:-1], side="right") - 1, 0, len(plan.accel) - 1)
    accel = np.where(t[:-1] < plan.t[-1], plan.accel[k], 0.0)
    # Speed and position beyond the old plan's end: hold the last speed, extrapolate along the heading.
    beyond = np.maximum(t - plan.t[-1], 0.0)
    xy += (
        beyond[:, None]
        * plan.speed[-1]
        * np.column_stack([np.cos(plan.heading[-1]), np.sin(plan.heading[-1])])
    )
    sigma_old = np.interp(tc, plan.t, plan.sigma) + beyond * plan.speed[-1]
    sigma = sigma_old - (request.s0 - plan.s0)
    states = np.zeros((len(t), plan.states.shape[1]))
    for i, column in enumerate(plan.states.T):
        states[:, i] = np.interp(tc, plan.t, column)
    controls = plan.controls[k]
    return replace(
        plan,
        t=t,
        xy=xy,
        heading=heading,
        speed=speed,
        accel=accel,
        sigma=sigma,
        states=states,
        controls=controls,
        success=False,
        status=status,
        fallback=True,
        message=message,
        cost=float("nan"),
        cost_terms={},
        iterations=0,
        s0=request.s0,
    )


def braking_plan(
    request: PlanRequest,
    deceleration: float,
    model: str,
    states: np.ndarray | None = None,
    status: str = "fallback",
    message: str = "",
) -> Plan:
    """Brake along the reference at ``deceleration`` (m/s^2, > 0) from the request's speed.

    Positions follow the request's reference p_X, p_Y from the closest point; used when a
    solve fails and there is no previous plan to reuse.
    """
    t_rel = request.step * np.arange(request.steps + 1)
    v0 = max(request.v0, 0.0)
    stop = v0 / deceleration if deceleration > 0 else np.inf
    tc = np.minimum(t_rel, stop)
    sigma = v0 * tc - 0.5 * deceleration * tc**2
    speed = np.maximum(v0 - deceleration * t_rel, 0.0)
    accel = np.where(t_rel[:-1] < stop, -deceleration, 0.0)
    return plan_along_reference(request, sigma, speed, accel, model, status, message, states)


def plan_along_reference(
    request: PlanRequest,
    sigma: np.ndarray,
    speed: np.ndarray,
    accel: np.ndarray,
    model: str,
    status: str,
    message: str,
    states: np.ndarray | None = None,
) -> Plan:
    """A fallback plan on the request's reference fit: positions and headings at the arc
    lengths ``sigma`` (K+1,) m, with ``speed`` (K+1,) m/s and ``accel`` (K,) m/s^2."""
    px, py = request.reference(sigma)
    heading = np.unwrap(np.arctan2(request.ref_y(sigma, 1), request.ref_x(sigma, 1)))
    return Plan(
        t=request.time + request.step * np.arange(request.steps + 1),
        xy=np.column_stack([px, py]),
        heading=heading,
        speed=speed,
        accel=accel,
        sigma=sigma,
        states=np.zeros((request.steps + 1, 0)) if states is None else states,
        controls=np.zeros((request.steps, 0)),
        model=model,
        success=False,
        status=status,
        fallback=True,
        message=message,
        s0=request.s0,
    )


GRIP_BRAKING_FLOOR = 0.2  # share of |a_min(v)| kept when a curve asks for all the grip


def grip_braking(
    request: PlanRequest,
    lateral_share: float = 0.0,
    share_distance: float = np.inf,
    substeps: int = 10,
) -> tuple[np.ndarray, np.ndarray]:
    """The hardest braking the friction ellipse leaves along the reference: arc lengths
    sigma (K+1,) m and speeds (K+1,) m/s at the request's stages.

    At speed v where the path's lateral limit is v_lat = sqrt(a_lat / |kappa|) (the request's
    speed-limit samples), cornering takes the share (v / v_lat)^2 of the lateral semi-axis,
    plus ``lateral_share`` (of beta) kept for a swerve off the path over the first
    ``share_distance`` m (:mod:`nearlimit.emergency`), and braking may use alpha sqrt(1 - share^2) of the envelope, at most |a_min(v)| and what the
    polygon's braking rows leave at that lateral acceleration: braking
    harder in a curve would take the grip the car needs to stay on it (the friction ellipse
    of paper eq. (11e)). Where the curve asks for all of it, ``GRIP_BRAKING_FLOOR`` |a_min|
    is kept so that the car still slows down."""
    env, dt = request.envelope, request.step / substeps
    braking_rows = env.tangential_room_lines()[1]
    sigma, v = 0.0, max(request.v0, 0.0)
    sigmas, speeds = [sigma], [v]
    for _ in range(request.steps):
        for _ in range(substeps):
            limit = float(np.interp(sigma, request.speed_limit_sigma, request.speed_limit))
            swerving = sigma < share_distance
            share = min((v / max(limit, 1e-6)) ** 2 + lateral_share * swerving, 1.0)
            full = abs(float(env.a_min(v)))
            lateral = share * env.beta
            polygon = min((room - slope * lateral for room, slope in braking_rows), default=full)
            room = min(env.alpha * np.sqrt(1.0 - share**2), max(polygon, 0.0), full)
            decel = max(room, GRIP_BRAKING_FLOOR * full)
            v_next = max(v - decel * dt, 0.0)
            sigma += 0.5 * (v + v_next) * dt
            v = v_next
        sigmas.append(sigma)
        speeds.append(v)
    return np.array(sigmas), np.array(speeds)


def grip_braking_plan(request: PlanRequest, model: str, status: str, message: str) -> Plan:
    """A plan that brakes as :func:`grip_braking` along the reference fit."""
    sigma, speed = grip_braking(request)
    accel = np.diff(speed) / request.step
    return plan_along_reference(request, sigma, speed, accel, model, status, message)


def fallback_plan(
    previous: Plan | None,
    request: PlanRequest,
    deceleration: float,
    model: str,
    status: str,
    message: str,
    solve_time_s: float,
    iterations: int = 0,
) -> Plan:
    """What a planner returns on a failed solve: ``previous`` shifted to the request's time,
    or a braking plan when there is none (or too little of it is left)."""
    plan = shift_plan(previous, request, status, message) if previous is not None else None
    if plan is None:
        plan = braking_plan(request, deceleration, model, status=status, message=message)
    return replace(plan, solve_time_s=solve_time_s, iterations=iterations)
