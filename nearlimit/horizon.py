"""Horizon preparation: the paper's Algorithm 1 (alg:control), lines 1-8.

From the vehicle state and the reference path: the closest point and its arc length s0,
the horizon, least-squares fits p_X, p_Y in sigma = s - s0, the maximum curvature, the
speed bound v_max and the relevant obstacles, packed into a
:class:`~nearlimit.planning.PlanRequest`.

Three choices differ from the paper's letter (the first two after docs/design.md "Pitfalls"),
each with the paper's behaviour kept as an option of :class:`HorizonConfig`:

- ``window="extended"`` fits on [s0 - 2 m, s0 + (v0 + a_max T / 2) T + 5 m] (the paper's
  [s0, s0 + v0 T] is too short when the plan accelerates); ``window="paper"`` keeps it.
- ``kappa_source="path"`` takes kappa_max from the reference path itself over [s0, s0 +
  v0 T] (the fits inflate curvature 2-3x where a straight meets a hairpin);
  ``kappa_source="fit"`` evaluates the fitted polynomials as the paper does.
- ``lateral_limit="envelope"`` bounds v_max by sqrt(beta / kappa) with the envelope's beta
  (8.2 m/s^2 for our car) rather than the paper's sqrt(mu g / kappa): asked for mu g, the
  double integrator cannot follow the curve and cuts it by metres (measured in closed loop).
- ``reference="spline"`` fits a cubic least-squares spline of ``spline_pieces`` equal
  pieces; ``reference="poly"`` fits the paper's single polynomial of ``fit_order`` (5). The
  single quintic misses the paper's path by 0.2 m at 10 m/s and by metres at 30 m/s
  (README "Reference fits"); the spline stays within 2 cm up to 30 m/s.

Beyond its end the path is continued by a straight line, so a horizon that reaches past the
end stays defined (the closed loop stops at the end).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from nearlimit.corridor import corridor_inset
from nearlimit.envelope import AccelerationEnvelope
from nearlimit.obstacles import Parabola, ParabolaMargins, PlacedObstacle, left_behind
from nearlimit.path import ReferencePath
from nearlimit.planning import DI, PlanRequest
from nearlimit.qss import limited_speeds
from nearlimit.reference import PiecewisePolynomial, fit_polynomial, fit_spline_uniform
from nearlimit.shared_sides import shared_sides
from nearlimit.swerve import (
    SWERVE_BRAKING_SHARE,
    SWERVE_SHARE,
    closing_speed,
    swerve_parabola,
    swerve_zones,
)
from numerics.constants import GRAVITY

DEFAULT_MARGINS = ParabolaMargins()  # the default car's (nearlimit.car)
_KAPPA_FLOOR = 1e-6  # 1/m, below this a path counts as straight (v_max = sqrt(beta / 1e-6))
# The MPCs' per-stage speed targets (docs/design.md pitfalls 4 and 44; 0.65 and 0.95 until the
# plans were driven on their own curve, pitfall 43):
STAGE_BRAKING_SHARE = 0.9  # share of |a_min(v)| they brake at (swerve zones: nearlimit.swerve)
STAGE_SPEED_FACTOR = 1.0  # share of the lateral limit sqrt(a_lat / kappa) they allow


@dataclass(frozen=True)
class HorizonConfig:
    """Settings of Algorithm 1 (defaults: the paper's T and h, the pitfall fixes of docs/design.md)."""

    horizon: float = 3.0  # s, T
    step: float = 0.2  # s, h
    reference: Literal["spline", "poly"] = "spline"
    fit_order: int = 5  # polynomial order of p_X, p_Y with reference="poly"
    spline_pieces: int = 48  # pieces with reference="spline": 2.6 m apart at 30 m/s
    window: Literal["extended", "paper"] = "extended"
    kappa_source: Literal["path", "fit"] = "path"
    lateral_limit: Literal["envelope", "paper"] = "envelope"  # v_max from beta or from mu g
    min_length: float = 10.0  # m, shortest horizon length (at low speed)
    behind: float = 2.0  # m, extended window: path kept behind s0
    ahead_extra: float = 5.0  # m, extended window: path kept past the predicted end
    fit_spacing: float = 0.25  # m, spacing of the path samples the fit uses
    obstacle_behind: float = 10.0  # m, obstacles this far behind s0 are still relevant
    obstacle_ahead_extra: float = 10.0  # m, and this far past the window's end
    speed_limit_samples: int = (
        61  # samples of the lateral limit sqrt(a_lat / |kappa|) over the window
    )
    road_bounds: bool = True  # requests carry the road's half width to the planners (False:
    # the planners see no road edge, as in the paper; the safety guard still checks it)
    swerve_parabolas: bool = True  # obstacles' parabolas opened to the car's speed
    # (nearlimit.swerve); False: each placed obstacle's own parabola, as in the paper
    shared_sides: bool = True  # obstacles side by side along the path passed on one side
    # (nearlimit.shared_sides); False: each on the side its own offset gives
    drop_passed: bool = True  # obstacles the car has left behind leave the planners' list
    # (nearlimit.obstacles.left_behind; the guard still checks them); False: kept
    passing_line: bool = True  # eq. (13)'s reference beside an obstacle moved to where its
    # parabola leaves the stage free (nearlimit.passing_line); False: the path, as the paper
    swerve_moves: bool = True  # swerve zones from the lateral move each obstacle still asks
    # of the car from where it is (nearlimit.swerve.swerve_zones); False: from the path

    def __post_init__(self):
        if not (self.horizon > 0 and self.step > 0):
            raise ValueError(f"horizon and step must be > 0, got {self.horizon}, {self.step}")
        if abs(self.horizon / self.step - round(self.horizon / self.step)) > 1e-9:
            raise ValueError(
                f"horizon {self.horizon} s is not a whole number of {self.step} s steps"
            )
        if self.window not in ("extended", "paper") or self.kappa_source not in ("path", "fit"):
            raise ValueError(
                f"unknown window {self.window!r} or kappa_source {self.kappa_source!r}"
            )


def reference_curvature(
    ref_x: PiecewisePolynomial, ref_y: PiecewisePolynomial, sigma
) -> np.ndarray:
    """Signed curvature (x'y'' - y'x'') / (x'^2 + y'^2)^(3/2) of (p_X, p_Y) at sigma, 1/m."""
    dx, dy = ref_x(sigma, 1), ref_y(sigma, 1)
    ddx, ddy = ref_x(sigma, 2), ref_y(sigma, 2)
    return (dx * ddy - dy * ddx) / np.maximum(dx**2 + dy**2, 1e-12) ** 1.5


def speed_bound(
    v0: float, a_max: float, horizon: float, lateral_accel: float, kappa_max: float
) -> float:
    """v_max of Algorithm 1, line 8: min(v0 + a_max(v0) T, sqrt(a_lat / kappa)), m/s.

    The paper takes a_lat = mu g; ``HorizonConfig.lateral_limit="envelope"`` takes the
    envelope's beta instead, the lateral acceleration the planning model can deliver.
    """
    return float(min(v0 + a_max * horizon, np.sqrt(lateral_accel / max(kappa_max, _KAPPA_FLOOR))))


def _lateral_offsets(placed: PlacedObstacle, path: ReferencePath, times: np.ndarray) -> np.ndarray:
    """m: the obstacle centre's signed distances from the path (left positive) where it stands,
    or, moving, at each of ``times`` (s, absolute); one lane offset for an obstacle that
    follows this path (``PathMotion``)."""
    obstacle = placed.obstacle
    if not obstacle.moving:
        return np.array([placed.lateral_offset])
    if obstacle.along is not None and obstacle.along.path is path:
        return np.array([obstacle.along.offset])
    centres = obstacle.centre_at(times)
    reach = float(np.max(np.hypot(*(centres - centres[0]).T))) + 25.0
    _, lateral = path.project(centres, s_hint=np.full(len(times), placed.s), window=reach)
    return np.asarray(lateral, dtype=float)


def swerve_moves(
    placed: list[PlacedObstacle],
    parabolas: tuple[Parabola, ...],
    car_lateral: float,
    path: ReferencePath,
    times: np.ndarray,
) -> tuple[float, ...]:
    """m, per obstacle: the lateral move its parabola still asks of a car ``car_lateral`` m
    from the path, eta_v - side (car_lateral - eta_o), the largest over the obstacle's
    distances eta_o from the path at ``times`` (:func:`_lateral_offsets`); <= 0 when the car
    is past the vertex on the passing side already (docs/design.md pitfall 50)."""
    return tuple(
        float(np.max(p.vertex_offset - p.side * (car_lateral - _lateral_offsets(o, path, times))))
        for o, p in zip(placed, parabolas, strict=True)
    )


def _within(
    placed: PlacedObstacle, path: ReferencePath, lo: float, hi: float, time: float, horizon: float
) -> bool:
    """Whether an obstacle is on [lo, hi] (m of arc length) at some time of the horizon: at
    its placed s, or, moving, where it will be at the horizon's end."""
    if lo <= placed.s <= hi:
        return True
    obstacle = placed.obstacle
    if not obstacle.moving:
        return False
    if (
        obstacle.along is not None
    ):  # its arc length is known: no search that could take a wrong branch
        s_end = obstacle.along.s + obstacle.along.speed * (time + horizon)
    else:
        end = obstacle.centre_at(time + horizon)  # a constant velocity or a sampled trajectory
        reach = float(np.hypot(*(end - obstacle.centre_at(time)))) + 25.0
        s_end, _ = path.project(end, s_hint=placed.s, window=reach)
    return lo <= float(s_end) <= hi or (placed.s - lo) * (float(s_end) - lo) < 0


def _car_reach(v0: float, a_max: float, a_min: float, t: np.ndarray) -> np.ndarray:
    """(K, 2) m: the nearest and farthest arc length from s0 a car at v0 m/s reaches after
    t (K,) s, braking at a_min (< 0) to a stop or accelerating at a_max m/s^2."""
    stop = v0 / max(-a_min, 1e-9)
    nearest = v0 * np.minimum(t, stop) + 0.5 * a_min * np.minimum(t, stop) ** 2
    return np.column_stack([nearest, v0 * t + 0.5 * max(a_max, 0.0) * t**2])


def _split_passed(
    near: list[PlacedObstacle],
    state: np.ndarray,
    s0: float,
    times: np.ndarray,
    margins: ParabolaMargins,
    drop: bool,
) -> tuple[list[PlacedObstacle], list[PlacedObstacle]]:
    """(kept, nearest first; left behind): the obstacles behind s0 that a car in ``state``
    (6,) can no longer meet at ``times`` (s) go to the second list
    (:func:`nearlimit.obstacles.left_behind`), when ``drop``."""
    heading = float(state[DI.PSI])
    behind = [
        drop and o.s < s0 and left_behind(o.obstacle, state[:2], heading, times, margins)
        for o in near
    ]
    kept = [o for o, gone in zip(near, behind, strict=True) if not gone]
    passed = [o for o, gone in zip(near, behind, strict=True) if gone]
    return sorted(kept, key=lambda o: abs(o.s - s0)), passed


def prepare_request(
    state,
    path: ReferencePath,
    envelope: AccelerationEnvelope,
    mu: float,
    obstacles: tuple[PlacedObstacle, ...] = (),
    time: float = 0.0,
    s_hint: float | None = None,
    config: HorizonConfig = HorizonConfig(),
    road_half_width: float = float("inf"),
    margins: ParabolaMargins = DEFAULT_MARGINS,
) -> PlanRequest:
    """Algorithm 1, lines 1-8, for a double-integrator state (6,) [X, Y, psi, v_x, v_y, v_psi].

    ``envelope`` is the envelope at its own mu_ref; it is scaled to ``mu`` here. ``s_hint``
    (m) keeps the closest-point search on the right branch of a path that comes back near
    itself (pass the previous s0). ``road_half_width`` (m) is the road's drivable half width
    (the planners' corridor, :mod:`nearlimit.corridor`; infinite: no edges). ``margins``
    are the car's, as its obstacles were placed with (the reach of an obstacle left behind,
    the corridor that weighs shared passing sides: docs/design.md pitfall 47). Raises ValueError naming the problem for a non-finite
    state or a non-positive mu.
    """
    x = np.asarray(state, dtype=float)
    if x.shape != (6,):
        raise ValueError(f"state must be (6,) [X, Y, psi, v_x, v_y, v_psi], got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        names = [DI(i).name for i in range(6) if not np.isfinite(x[i])]
        raise ValueError(f"state is not finite at {names}")
    if not mu > 0:
        raise ValueError(f"road friction mu must be > 0, got {mu}")
    env = envelope.scaled(mu)
    s0, car_lateral = path.project(x[:2], s_hint=s_hint)
    s0 = float(s0)
    v0 = max(float(x[DI.VX]), 0.0)
    a_max = float(env.a_max(v0))
    horizon_length = max(v0 * config.horizon, config.min_length)
    if config.window == "paper":
        window = (0.0, horizon_length)
    else:
        reach = max((v0 + max(a_max, 0.0) * config.horizon / 2) * config.horizon, config.min_length)
        window = (-min(config.behind, s0), reach + config.ahead_extra)
    n_fit = (
        max(int(np.ceil((window[1] - window[0]) / config.fit_spacing)), 4 * config.fit_order) + 1
    )
    sigma_fit = np.linspace(window[0], window[1], n_fit)
    xy_fit = path.extended_offset_point(s0 + sigma_fit)
    if config.reference == "poly":
        ref_x = fit_polynomial(sigma_fit, xy_fit[:, 0], config.fit_order)
        ref_y = fit_polynomial(sigma_fit, xy_fit[:, 1], config.fit_order)
    else:
        ref_x, ref_y = fit_spline_uniform(window[0], window[1], xy_fit, config.spline_pieces)

    if config.kappa_source == "path":
        kappa_max = path.max_abs_curvature(s0, min(s0 + horizon_length, path.length))
    else:
        sigma_k = np.linspace(0.0, horizon_length, 200)
        kappa_max = float(np.max(np.abs(reference_curvature(ref_x, ref_y, sigma_k))))
    lateral_accel = env.beta if config.lateral_limit == "envelope" else mu * GRAVITY
    v_max = speed_bound(v0, a_max, config.horizon, lateral_accel, kappa_max)

    sigma_lim = np.linspace(0.0, window[1], config.speed_limit_samples)
    kappa_lim = np.abs(path.curvature_at(s0 + sigma_lim)) * (s0 + sigma_lim <= path.length)
    speed_limit = np.sqrt(lateral_accel / np.maximum(kappa_lim, _KAPPA_FLOOR))

    lo, hi = s0 - config.obstacle_behind, s0 + window[1] + config.obstacle_ahead_extra
    near = [o for o in obstacles if _within(o, path, lo, hi, time, config.horizon)]
    times = time + np.linspace(0.0, config.horizon, round(config.horizon / config.step) + 1)
    relevant, passed = _split_passed(near, x, s0, times, margins, config.drop_passed)
    if config.shared_sides:
        car_sigma = _car_reach(v0, a_max, float(env.a_min(v0)), times - time)
        corridor = road_half_width - corridor_inset(margins.half_width)
        relevant = shared_sides(relevant, s0, time, times, car_sigma, float(car_lateral), corridor)
    parabolas = tuple(
        swerve_parabola(o.parabola, closing_speed(o, v0, time), SWERVE_SHARE, env.beta)
        if config.swerve_parabolas
        else o.parabola
        for o in relevant
    )
    moves = (
        swerve_moves(relevant, parabolas, float(car_lateral), path, times)
        if config.swerve_moves
        else ()
    )
    return PlanRequest(
        time=float(time),
        state=x,
        s0=s0,
        horizon=config.horizon,
        step=config.step,
        ref_x=ref_x,
        ref_y=ref_y,
        fit_window=(float(window[0]), float(window[1])),
        kappa_max=float(kappa_max),
        v_max=v_max,
        mu=float(mu),
        envelope=env,
        obstacles=parabolas,
        obstacle_sigma=tuple(float(o.s - s0) for o in relevant),
        obstacle_circles=tuple(o.obstacle for o in relevant),
        passed_circles=tuple(o.obstacle for o in passed),
        road_half_width=float(road_half_width) if config.road_bounds else float("inf"),
        speed_limit_sigma=sigma_lim,
        speed_limit=speed_limit,
        passing_line=config.passing_line,
        swerve_moves=moves,
    )


def stage_speed_profile(
    request: PlanRequest,
    braking_share: float = STAGE_BRAKING_SHARE,
    speed_factor: float = 1.0,
) -> np.ndarray:
    """The quasi-steady-state speeds (m,) m/s over the request's speed-limit samples that
    :func:`stage_speed_bounds` interpolates (see there); computed once per request. Where the
    car may be swerving around an obstacle (:func:`nearlimit.swerve.swerve_zones`) the swerve
    and the curve share the grip: the lateral limit there leaves the swerve its
    ``SWERVE_SHARE`` of the envelope's lateral semi-axis, sqrt((1 - share) a_lat / |kappa|),
    and the targets brake at no more than ``SWERVE_BRAKING_SHARE`` of a_min(v). The grip is
    shared only where a move is still to be made (the request's ``swerve_moves``); the braking
    near every obstacle, also one the car is beside already (docs/design.md pitfall 50)."""
    swerving = swerve_zones(request, SWERVE_SHARE)
    near = swerve_zones(request, SWERVE_SHARE, from_car=False)
    grip = np.where(swerving, np.sqrt(1.0 - SWERVE_SHARE), 1.0)
    limit = speed_factor * grip * request.speed_limit
    braking = np.where(near, min(braking_share, SWERVE_BRAKING_SHARE), braking_share)
    return limited_speeds(request.speed_limit_sigma, limit, request.envelope, np.inf, braking)


def stage_speed_bounds(
    request: PlanRequest,
    sigma: np.ndarray | None,
    braking_share: float = STAGE_BRAKING_SHARE,
    speed_factor: float = 1.0,
    profile: np.ndarray | None = None,
) -> np.ndarray:
    """Per-stage speed targets (K,) for the states k = 1..K, m/s (beyond the paper, pitfall 4).

    Without ``sigma`` every stage gets the paper's single v_max. With the predicted arc
    lengths sigma (K+1,), stage k gets
    the quasi-steady-state speed at sigma_k (:func:`nearlimit.qss.limited_speeds` over the
    request's speed-limit samples): the lateral limit ``speed_factor`` sqrt(a_lat / |kappa|),
    accelerating with what the friction ellipse leaves, braking at ``braking_share`` of
    a_min(v) for the curves ahead, and at most the paper's v0 + a_max T. Either way no target
    exceeds the request's ``speed_target_cap``. The plan slows for a
    curve only when it has to, not as soon as the curve enters the horizon, and it is not
    asked for speeds beyond reach (which it would trade for lateral error).

    ``profile`` is :func:`stage_speed_profile` of the request when the caller has it already
    (planner_convex evaluates the bounds at every iteration).

    Near obstacles the targets are the same; what the swerve needs enters through the
    obstacles' parabolas, opened to the car's speed (:func:`nearlimit.swerve.swerve_parabola`).
    Capping the targets by eq. (1) of :mod:`nearlimit.swerve` as well was measured and
    left out: the car slowed for every obstacle it had not yet moved aside for, the narrower
    parabolas of the lower speeds delayed the move, and 5 of 7 runs stalled (docs/design.md).
    """
    cap = request.speed_target_cap
    if sigma is None:
        return np.full(request.steps, min(request.v_max, cap))
    if profile is None:
        profile = stage_speed_profile(request, braking_share, speed_factor)
    v_accel = min(request.v0 + request.a_max * request.horizon, cap)
    return np.minimum(v_accel, np.interp(sigma[1:], request.speed_limit_sigma, profile))
