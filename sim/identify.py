"""Identification of the acceleration envelope by random sampling of the plant.

The paper's section III (and its reference [Altche2017]): for a grid of initial
longitudinal speeds v_x0, draw initial lateral speeds v_y0 in [-0.2 v_x0, 0.2 v_x0] (zero
yaw rate), steering angles and wheel torques within the car's limits; simulate; record the
accelerations the tire forces produce. Then fit the paper's shapes to the sampled sets.

Choices, each measured (README "Acceleration envelope"):

- **State at the start of a sample**: the plant's :meth:`~sim.plant.Plant.rolling_state`:
  wheels rolling at the ground speed, suspension at static equilibrium, yaw rate zero.
- **Inputs**: steering uniform in [-max_steer, max_steer]; half the samples drive (total
  rear torque uniform in [0, drive limit at that speed], split equally: an open
  differential), half brake (total brake torque uniform in [0, the torque that brings the
  front wheels to their 3000 N m cap], split 66/34 front/rear).
- **Hold time**: the body's position and velocities are frozen at the sampled state
  (``Plant(hold_body=True)``) while the wheel spins, roll and pitch evolve under the held
  inputs: the recorded accelerations belong exactly to (v_x0, v_y0, zero yaw rate), with
  the wheel slip settled (milliseconds) and the load transfer developed (pitch mode
  9.6 rad/s, damping ratio 0.38: it overshoots, then rings down). Inputs are held for
  ``hold_time`` = 0.5 s and the accelerations averaged over the last ``average_window`` =
  0.1 s: within 0.5 % of their 1 s values for full braking, full drive and a saturated step
  steer (measured by :func:`hold_time_study`; README "Acceleration envelope"). Letting the
  body move instead changes the state the sample was drawn for: in 0.15 s of full braking
  the speed drops by 1.5 m/s, and at 5 m/s a held steering angle builds enough yaw rate to
  shrink the measured lateral set by a third.
- **What is recorded**: a_x = (sum F_x - F_aero) / M and a_y = sum F_y / M in the vehicle
  frame (what u_x, u_y of f_2di stand for: dV_x/dt and dV_y/dt of eq. (1) free of the
  yaw-rate coupling terms) and a_psi from eq. (2a).
"""

from __future__ import annotations

import itertools
import logging
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linprog, minimize
from scipy.spatial import ConvexHull

from nearlimit.envelope import AccelerationEnvelope
from sim.plant import Plant, S
from sim.vehicle import VehicleParams, drive_torque_limit, split_torques

logger = logging.getLogger(__name__)

CONTROL_BLOCK = 10  # plant steps per call (10 ms at dt = 1 ms)


@dataclass(frozen=True)
class IdentificationConfig:
    """How the envelope is sampled (defaults: enough samples for the fits to converge)."""

    speeds: tuple[float, ...] = (5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0)  # m/s, v_x0 grid
    samples_per_speed: int = 2500
    lateral_speed_ratio: float = 0.2  # v_y0 / v_x0 bound, the paper's 0.2
    hold_time: float = 0.5  # s, inputs held this long (body state frozen)
    average_window: float = 0.1  # s, accelerations averaged over the end of the hold
    seed: int = 0
    chunk: int = 250  # samples per worker task (a fixed split keeps results seed-determined)


@dataclass(frozen=True)
class AccelerationSamples:
    """Sampled inputs and accelerations, arrays (n,)."""

    v0: np.ndarray  # m/s, initial longitudinal speed
    vy0: np.ndarray  # m/s, initial lateral speed
    steer: np.ndarray  # rad
    drive: np.ndarray  # N m, total drive torque
    brake: np.ndarray  # N m, total brake torque
    ax: np.ndarray  # m/s^2
    ay: np.ndarray  # m/s^2
    yaw_acc: np.ndarray  # rad/s^2

    def at_speed(self, v0: float) -> np.ndarray:
        """Boolean mask of the samples drawn at initial speed v0."""
        return np.isclose(self.v0, v0)


_PLANTS: dict = {}


def _plant(vehicle: VehicleParams, mu: float) -> Plant:
    """One compiled plant per worker process and (vehicle, mu)."""
    key = (vehicle, mu)
    if key not in _PLANTS:
        _PLANTS[key] = Plant(vehicle, mu=mu, block=CONTROL_BLOCK, hold_body=True)
    return _PLANTS[key]


def _max_brake_total(vehicle: VehicleParams) -> float:
    """Total brake torque at which the front wheels reach their cap, N m."""
    return 2 * vehicle.max_brake_torque / vehicle.brake_front_share


def _simulate_chunk(task) -> dict[str, np.ndarray]:
    vehicle, mu, config, speed, seed, count = task
    plant = _plant(vehicle, mu)
    rng = np.random.default_rng(seed)
    hold_blocks = max(round(config.hold_time / (plant.dt * CONTROL_BLOCK)), 1)
    average_blocks = min(
        max(round(config.average_window / (plant.dt * CONTROL_BLOCK)), 1), hold_blocks
    )
    out = {k: np.empty(count) for k in ("vy0", "steer", "drive", "brake", "ax", "ay", "yaw_acc")}
    for i in range(count):
        vy0 = rng.uniform(-1.0, 1.0) * config.lateral_speed_ratio * speed
        steer = rng.uniform(-vehicle.max_steer, vehicle.max_steer)
        state = plant.rolling_state(speed, lateral_speed=vy0)
        if rng.random() < 0.5:
            drive = rng.uniform(0.0, 1.0) * drive_torque_limit(vehicle, state[S.OMEGA_RL])
            brake = 0.0
        else:
            drive, brake = 0.0, rng.uniform(0.0, _max_brake_total(vehicle))
        drive_w, brake_w = split_torques(vehicle, drive, brake, state[S.OMEGA_RL])
        inputs = np.concatenate([drive_w, brake_w, [steer]])
        acc = np.zeros(3)
        for block in range(hold_blocks):
            state = plant.step(state, inputs, CONTROL_BLOCK)
            if block >= hold_blocks - average_blocks:
                o = plant.outputs(state, inputs)
                acc += (o.ax, o.ay, o.yaw_acc)
        acc /= average_blocks
        for key, value in zip(
            out,
            (vy0, steer, drive, brake, acc[0], acc[1], acc[2]),
            strict=True,
        ):
            out[key][i] = value
    return out


def sample_accelerations(
    config: IdentificationConfig = IdentificationConfig(),
    vehicle: VehicleParams | None = None,
    mu: float = 1.0,
    workers: int | None = None,
    progress: Callable[[int], None] | None = None,
) -> AccelerationSamples:
    """Random sampling of the plant (module docstring). Deterministic for a given seed.

    ``workers``: processes (default: all cores; 1 runs in this process). ``progress`` is
    called with the number of samples finished by each completed task.
    """
    vehicle = vehicle or VehicleParams()
    tasks = []
    seeds = np.random.SeedSequence(config.seed).spawn(len(config.speeds))
    for speed, seed in zip(config.speeds, seeds, strict=True):
        chunks = -(-config.samples_per_speed // config.chunk)
        for k, child in enumerate(seed.spawn(chunks)):
            count = min(config.chunk, config.samples_per_speed - k * config.chunk)
            tasks.append((vehicle, float(mu), config, float(speed), child, count))
    workers = workers or os.cpu_count() or 1
    if workers == 1:
        results = []
        for task in tasks:
            results.append(_simulate_chunk(task))
            if progress:
                progress(task[-1])
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            results = []
            for task, result in zip(tasks, pool.map(_simulate_chunk, tasks), strict=True):
                results.append(result)
                if progress:
                    progress(task[-1])
    v0 = np.concatenate([np.full(t[-1], t[3]) for t in tasks])
    merged = {k: np.concatenate([r[k] for r in results]) for k in results[0]}
    return AccelerationSamples(v0=v0, **merged)


def hold_time_study(
    vehicle: VehicleParams | None = None,
    speed: float = 20.0,
    config: IdentificationConfig = IdentificationConfig(),
    settle: float = 1.0,
) -> dict[str, float]:
    """How far the hold-and-average estimate is from the settled accelerations.

    Three extreme samples at ``speed`` (full braking, full drive, a saturated step steer
    sliding at v_y0 = -0.1 v_x0): for each, the relative difference between the acceleration
    averaged as :func:`sample_accelerations` does and its value averaged over the last
    ``average_window`` of a ``settle``-second hold. Returns {case: relative difference}.
    """
    vehicle = vehicle or VehicleParams()
    plant = _plant(vehicle, 1.0)
    period = plant.dt * CONTROL_BLOCK
    hold, window, total = (
        round(t / period) for t in (config.hold_time, config.average_window, settle)
    )
    cases = {
        "full braking": (0.0, _max_brake_total(vehicle), 0.0, 0.0, 0),
        "full drive": (vehicle.max_drive_torque, 0.0, 0.0, 0.0, 0),
        "step steer": (0.0, 0.0, 0.3, -0.1, 1),
    }
    result = {}
    for name, (drive, brake, steer, vy_ratio, axis) in cases.items():
        state = plant.rolling_state(speed, lateral_speed=vy_ratio * speed)
        drive_w, brake_w = split_torques(vehicle, drive, brake, state[S.OMEGA_RL])
        inputs = np.concatenate([drive_w, brake_w, [steer]])
        trace = []
        for _ in range(total):
            state = plant.step(state, inputs, CONTROL_BLOCK)
            o = plant.outputs(state, inputs)
            trace.append((o.ax, o.ay)[axis])
        trace = np.array(trace)
        estimate, settled = trace[hold - window : hold].mean(), trace[-window:].mean()
        result[name] = float(abs(estimate - settled) / abs(settled))
    return result


# ---------------------------------------------------------------- fitting
_DIRECTIONS = np.linspace(-np.pi, np.pi, 721)[:-1]
_UNIT = np.column_stack([np.cos(_DIRECTIONS), np.sin(_DIRECTIONS)])


def hull_radius(points: np.ndarray) -> np.ndarray:
    """Distance from the origin to the convex hull's boundary along each of the 720 directions.

    points: (n, 2) [a_x, a_y]; the origin must lie inside the hull (coasting is feasible).
    """
    hull = ConvexHull(points)
    normals, offsets = hull.equations[:, :2], hull.equations[:, 2]
    if np.any(offsets >= 0):
        raise ValueError("the sampled set does not contain zero acceleration")
    proj = _UNIT @ normals.T  # (directions, facets)
    with np.errstate(divide="ignore"):
        dist = np.where(proj > 1e-12, -offsets / proj, np.inf)
    return dist.min(axis=1)


def region_radius(alpha, beta, slope, rhs, a_min, a_max) -> np.ndarray:
    """Distance from the origin to the boundary of the fitted region along each direction."""
    c, s = _UNIT[:, 0], _UNIT[:, 1]
    ellipse = 1.0 / np.sqrt((c / alpha) ** 2 + (s / beta) ** 2)
    radii = [ellipse]
    for row in ((slope, 1.0), (slope, -1.0)):
        proj = row[0] * c + row[1] * s
        radii.append(np.where(proj > 1e-12, rhs / np.maximum(proj, 1e-12), np.inf))
    radii.append(np.where(c > 1e-12, a_max / np.maximum(c, 1e-12), np.inf))
    radii.append(np.where(c < -1e-12, a_min / np.minimum(c, -1e-12), np.inf))
    return np.min(radii, axis=0)


def _area(radius: np.ndarray) -> float:
    return 0.5 * float(np.sum(radius**2)) * (2 * np.pi / len(radius))


def boundary_share_inside(region: np.ndarray, hull: np.ndarray, tolerance: float = 1e-9) -> float:
    """Share of the fitted region's boundary length that lies inside the sampled hull."""
    points = region[:, None] * _UNIT
    lengths = np.hypot(*(np.roll(points, -1, axis=0) - points).T)
    inside = region <= hull * (1 + tolerance)
    return float(np.sum(lengths * inside) / np.sum(lengths))


@dataclass(frozen=True)
class SpeedFit:
    """Quality of the fitted envelope at one speed."""

    speed: float  # m/s
    boundary_inside: float  # share of the fitted boundary inside the sampled hull (goal >= 0.99)
    area_covered: float  # fitted area / sampled hull area (goal >= 0.85)
    a_min_sampled: float  # m/s^2, sampled extreme at zero lateral acceleration
    a_max_sampled: float  # m/s^2


@dataclass(frozen=True)
class EnvelopeFit:
    """The fitted envelope and how well it fits."""

    envelope: AccelerationEnvelope
    per_speed: tuple[SpeedFit, ...]
    gamma_r2: float  # coefficient of determination of a_psi = gamma a_y
    extra: dict = field(default_factory=dict, compare=False)


def _polyfit_below(speeds, values, degree):
    """Polynomial (lowest order first) below every (speed, value) with the largest mean value.

    A linear programme: maximize sum_i p(v_i) subject to p(v_i) <= value_i. The result is
    the tightest conservative polynomial of that degree (it touches degree + 1 points).
    """
    vander = np.vander(np.asarray(speeds, dtype=float), degree + 1, increasing=True)
    result = linprog(
        -vander.sum(axis=0),
        A_ub=vander,
        b_ub=np.asarray(values, dtype=float),
        bounds=[(None, None)] * (degree + 1),
    )
    if not result.success:
        raise RuntimeError(f"conservative polynomial fit failed: {result.message}")
    return result.x


def _largest_bounds(
    shape: np.ndarray, hull: np.ndarray, forward_limit: float, backward_limit: float
) -> tuple[float, float]:
    """Largest a_max >= 0 and smallest a_min <= 0 that cut ``shape`` to fit inside ``hull``.

    Wherever the shape reaches beyond the hull along direction phi, the cut a_x <= a_max (for
    cos phi > 0) or a_x >= a_min (cos phi < 0) must pass inside the hull there:
    a_max <= hull(phi) cos phi. Directions straight across (cos phi = 0) cannot be cut, and
    give a_max = a_min = 0 (the shape does not fit at any bounds).
    """
    cos = _UNIT[:, 0]
    beyond = shape > hull * (1 + 1e-12)
    if np.any(beyond & (np.abs(cos) < 1e-9)):
        return 0.0, 0.0
    ahead, behind = beyond & (cos > 0), beyond & (cos < 0)
    a_max = min(forward_limit, float(np.min(hull[ahead] * cos[ahead], initial=np.inf)))
    a_min = max(backward_limit, float(np.max(hull[behind] * cos[behind], initial=-np.inf)))
    return max(a_max, 0.0), min(a_min, 0.0)


def fit_envelope(
    samples: AccelerationSamples, mu: float = 1.0, metadata: dict | None = None
) -> EnvelopeFit:
    """Fit the paper's shapes (ellipse, symmetric polygon, a_min/a_max polynomials, gamma).

    The fitted region is an inner approximation of each speed's sampled set (its convex
    hull). For a candidate shape (alpha, beta, the polygon's slope and right-hand side), the
    per-speed bounds a_max, a_min are the largest that keep the region inside the hull
    (:func:`_largest_bounds`, closed form); a_min(v0), a_max(v0) are then the tightest
    quadratic and linear polynomials (the paper's degrees) that never exceed those bounds
    (a linear programme), so the region stays inside every hull. Nelder-Mead, started from
    the best point of a coarse grid, picks the shape that maximizes the summed area.
    """
    speeds = np.array(sorted(set(samples.v0.tolist())))
    hulls = [
        hull_radius(np.column_stack([samples.ax[m], samples.ay[m]]))
        for m in (samples.at_speed(v) for v in speeds)
    ]
    forward = int(np.argmin(np.abs(_DIRECTIONS)))
    backward = int(np.argmin(np.abs(np.abs(_DIRECTIONS) - np.pi)))
    left = int(np.argmin(np.abs(_DIRECTIONS - np.pi / 2)))
    right = int(np.argmin(np.abs(_DIRECTIONS + np.pi / 2)))
    a_max_sampled = np.array([h[forward] for h in hulls])
    a_min_sampled = -np.array([h[backward] for h in hulls])
    pv = np.polynomial.polynomial.polyval

    def solve(theta):
        alpha, beta, slope, rhs = theta
        shape = region_radius(alpha, beta, slope, rhs, a_min=-np.inf, a_max=np.inf)
        bounds = [
            _largest_bounds(shape, hull, amax, amin)
            for hull, amax, amin in zip(hulls, a_max_sampled, a_min_sampled, strict=True)
        ]
        bounds = np.array(bounds)
        amax_c = _polyfit_below(speeds, bounds[:, 0], 1)
        amin_c = -_polyfit_below(speeds, -bounds[:, 1], 2)
        return amax_c, amin_c

    def area_total(theta):
        alpha, beta, slope, rhs = theta
        if min(alpha, beta, slope, rhs) <= 0:
            return 0.0
        amax_c, amin_c = solve(theta)
        total = 0.0
        for v in speeds:
            a_max, a_min = pv(v, amax_c), pv(v, amin_c)
            if a_max <= 0 or a_min >= 0:
                return 0.0
            total += _area(region_radius(alpha, beta, slope, rhs, a_min=a_min, a_max=a_max))
        return total

    # The area is not concave in the shape: start Nelder-Mead from the best point of a grid.
    braking = float(np.median(-a_min_sampled))
    lateral = float(min(min(h[left], h[right]) for h in hulls))
    grid = itertools.product(
        (0.9 * braking, braking, 1.1 * braking),
        (0.85 * lateral, 0.92 * lateral, lateral),
        (1.5, 2.5, 3.5),
        (9.0, 12.0, 15.0),
    )
    theta0 = max((np.array(theta) for theta in grid), key=area_total)
    result = minimize(
        lambda th: -area_total(th),
        theta0,
        method="Nelder-Mead",
        options={"maxiter": 4000, "xatol": 1e-4, "fatol": 1e-7},
    )
    alpha, beta, slope, rhs = (float(v) for v in result.x)
    amax_c, amin_c = solve(result.x)
    gamma = float(np.sum(samples.ay * samples.yaw_acc) / np.sum(samples.ay**2))
    residual = samples.yaw_acc - gamma * samples.ay
    gamma_r2 = 1.0 - float(
        np.sum(residual**2) / np.sum((samples.yaw_acc - samples.yaw_acc.mean()) ** 2)
    )
    envelope = AccelerationEnvelope(
        alpha=alpha,
        beta=beta,
        polygon_a=((slope, 1.0), (slope, -1.0)),
        polygon_b=(rhs, rhs),
        a_min_coeffs=tuple(float(c) for c in amin_c),
        a_max_coeffs=tuple(float(c) for c in amax_c),
        gamma=gamma,
        mu_ref=float(mu),
        metadata={"speeds": speeds.tolist(), **(metadata or {})},
    )
    per_speed = []
    for i, (v, hull) in enumerate(zip(speeds, hulls, strict=True)):
        region = region_radius(
            alpha, beta, slope, rhs, a_min=envelope.a_min(v), a_max=envelope.a_max(v)
        )
        per_speed.append(
            SpeedFit(
                speed=float(v),
                boundary_inside=boundary_share_inside(region, hull),
                area_covered=_area(region) / _area(hull),
                a_min_sampled=float(a_min_sampled[i]),
                a_max_sampled=float(a_max_sampled[i]),
            )
        )
    return EnvelopeFit(
        envelope,
        tuple(per_speed),
        gamma_r2,
        {"optimizer": str(result.message), "evaluations": int(result.nfev)},
    )
