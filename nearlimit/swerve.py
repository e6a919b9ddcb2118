"""Obstacle parabolas opened to the swerve the car can drive at its speed (beyond the paper).

Moving sideways by ``d`` m with at most ``a`` m/s^2 of lateral acceleration, from no lateral
speed to no lateral speed (full acceleration toward the passing side for half the time, full
deceleration for the other half), takes t = 2 sqrt(d / a); at a constant forward speed v the
car covers

    L(d, v, a) = 2 v sqrt(d / a)                                             (1)

metres of road meanwhile: the shortest distance in which the swerve fits. The paper's
parabola p_o = eta_v - side eta - c xi^2 around an obstacle (:mod:`nearlimit.obstacles`) asks
for the whole lateral move within xi = sqrt(eta_v / c) of the obstacle; with its fixed c (a
0.5 m vertex clearance above the grown shape) that is 8-9 m, which at 15 m/s leaves 0.6 s
for a 2.5 m move (28 m/s^2; the car has 8.2). The parabola drops by d within L of its vertex
when c = a / (4 v^2); :func:`swerve_parabola` opens each obstacle's parabola at least that
wide for the car's current speed, so the planner starts moving aside where the swerve must
start. A wider parabola still holds the grown shape, so the collision guarantee stands.

Measured on paper-obstacles and random seeds 1-3 (static) and 4-6 (moving), nlp and scp,
mu = 1, with the safety guard, the road corridor and grip-limited emergency braking: with the
opened parabolas and the swerve zones below, 11 of 14 runs ended clean (finished, no
collision, no road departure, no unsafe plan driven). Measured on nlp alone while building
it (swerve share 0.7, no zones yet): with the fixed parabolas 4 of 7 runs clean and two
collided while tracking checked plans, with the opened ones 4 of 7 and none collided; opening
them further at low speed (to the speed the car would like to pass at) left 1 of 7 clean, and
so did capping the speed targets by the speed at which eq. (1) fits before each obstacle: the
car slowed for every obstacle it had not moved aside for yet, and the narrower parabolas of
the lower speeds delayed the move further. A share of 0.7 left 2 of 7 scp runs clean, 0.4 and
0.5 (with the zones) 9 of 14 each; the 0.25 m check margin of the guard then made it 11.

Where the car may be swerving (:func:`swerve_zones`), the curve and the swerve share the
grip: the per-stage speed targets' lateral limit there is sqrt((1 - share) beta / |kappa|)
(:func:`nearlimit.horizon.stage_speed_profile`); without it scp slid out of a 71 m curve at
23 m/s while swerving around an obstacle on its outside.
"""

from __future__ import annotations

import numpy as np

from nearlimit.obstacles import Parabola, PlacedObstacle, widened
from nearlimit.planning import PlanRequest
from nearlimit.stage_obstacles import stage_obstacle_sigma

SWERVE_SHARE = 0.5  # share of the envelope's lateral limit beta a planned swerve may use
SWERVE_BRAKING_SHARE = 0.65  # share of |a_min(v)| the speed targets brake at in a swerve zone
# (docs/design.md pitfall 44: 0.9 there, with the full lateral limit, left paper-obstacles'
# road at the hairpin after its fifth obstacle)
SWERVE_FLOOR_SPEED = 5.0  # m/s: below it a parabola stays as open as at this speed
HELD_MOVE = 0.25  # m: a lateral move left at most this is held, not swerved (about the
# tracking error beside an obstacle; docs/design.md pitfall 50)
VELOCITY_STEP = 0.05  # s, half the central difference that measures an obstacle's velocity


def swerve_distance(displacement, speed, lateral_accel: float) -> np.ndarray:
    """Eq. (1), m: the road a lateral move of ``displacement`` m (>= 0) takes at ``speed``
    m/s with ``lateral_accel`` m/s^2 (arrays broadcast)."""
    d = np.maximum(np.asarray(displacement, dtype=float), 0.0)
    return 2.0 * np.asarray(speed, dtype=float) * np.sqrt(d / lateral_accel)


def swerve_parabola(parabola: Parabola, speed: float, share: float, beta: float) -> Parabola:
    """``parabola`` opened to c = a / (4 v^2) with a = ``share`` ``beta`` m/s^2 at ``speed``
    v m/s (at least ``SWERVE_FLOOR_SPEED``), or left as it is when it is wider already.

    The floor keeps a braking car from closing the parabola in front of itself: with c rising
    as 1 / v^2, a car slowing toward an obstacle near its path saw the parabola's edge retreat
    with it and came to rest there, on the path, a few metres short (docs/design.md pitfall
    35)."""
    return widened(parabola, share * beta / (4.0 * max(speed, SWERVE_FLOOR_SPEED) ** 2))


def closing_speed(placed: PlacedObstacle, speed: float, time: float) -> float:
    """m/s: how fast a car at ``speed`` m/s along the path gains on ``placed``'s obstacle at
    ``time`` s: its speed less the obstacle's velocity along the parabola's axis (the path's
    tangent where the obstacle was placed; a central difference of its predicted centres). The
    stages see a moving obstacle's parabola where the obstacle will be (:mod:`nearlimit.stage_obstacles`),
    so eq. (1) holds in the obstacle's frame, at this speed: a car following an obstacle at
    4.4 m/s from 16 m/s has 2 (16 - 4.4) sqrt(d / a) of road to swerve in, not 2 16 sqrt(d / a)."""
    obstacle = placed.obstacle
    if not obstacle.moving:
        return float(speed)
    before, after = obstacle.centre_at(np.array([time - VELOCITY_STEP, time + VELOCITY_STEP]))
    axis = placed.parabola.axis_heading
    along = float((after - before) @ np.array([np.cos(axis), np.sin(axis)])) / (2 * VELOCITY_STEP)
    return float(speed) - along


def swerve_zones(
    request: PlanRequest, share: float = SWERVE_SHARE, from_car: bool = True
) -> np.ndarray:
    """(m,) bool over the request's speed-limit samples: True where the car may be swerving
    around an obstacle: from the swerve's start (eq. (1) for the lateral move the obstacle
    asks, at the request's v_max, before the grown shape) to the obstacle's far side, at every
    position the obstacle takes over the horizon (:func:`stage_obstacle_sigma`).

    The move is the request's ``swerve_moves`` (from where the car is), else (none, or
    ``from_car`` False) the parabola's whole vertex offset (from the path). From the car, an
    obstacle whose move is at most ``HELD_MOVE`` has no zone: the car passes it on the line
    it holds (docs/design.md pitfall 50)."""
    sigma = request.speed_limit_sigma
    zones = np.zeros(len(sigma), dtype=bool)
    if not request.obstacles:
        return zones
    lateral_accel = share * request.envelope.beta
    moved = stage_obstacle_sigma(request, len(request.obstacles))
    use_moves = from_car and bool(request.swerve_moves)
    moves = request.swerve_moves if use_moves else [p.vertex_offset for p in request.obstacles]
    for j, (parabola, move) in enumerate(zip(request.obstacles, moves, strict=True)):
        if use_moves and move <= HELD_MOVE:
            continue
        lead = float(swerve_distance(move, request.v_max, lateral_accel))
        first = min(request.obstacle_sigma[j], float(moved[:, j].min()))
        last = max(request.obstacle_sigma[j], float(moved[:, j].max()))
        zones |= (sigma >= first - parabola.half_length - lead) & (
            sigma <= last + parabola.half_length
        )
    return zones
