"""Fitting the paper's envelope shapes to sampled acceleration sets (paper section III).

The fit keeps the paper's shapes (friction ellipse, polygon, a_min(v0), a_max(v0)) and is an
inner approximation of each speed's sampled set (its convex hull): for a candidate shape the
per-speed a_min / a_max are the largest cuts that keep the region inside the hull; the
polynomials (quadratic, linear) are the tightest ones below those cuts (a linear programme);
Nelder-Mead from a grid maximizes the covered area (README "Acceleration envelope").
Directions are 720 rays from the origin of the (a_x, a_y) plane.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linprog, minimize
from scipy.spatial import ConvexHull

from identification.sampling import AccelerationSamples
from nearlimit.envelope import AccelerationEnvelope

DIRECTIONS = np.linspace(-np.pi, np.pi, 721)[:-1]
UNIT = np.column_stack([np.cos(DIRECTIONS), np.sin(DIRECTIONS)])


def hull_radius(points: np.ndarray) -> np.ndarray:
    """Distance from the origin to the convex hull's boundary along each of the 720 directions.

    points: (n, 2) [a_x, a_y]; the origin must lie inside the hull (coasting is feasible).
    """
    hull = ConvexHull(points)
    normals, offsets = hull.equations[:, :2], hull.equations[:, 2]
    if np.any(offsets >= 0):
        raise ValueError("the sampled set does not contain zero acceleration")
    proj = UNIT @ normals.T  # (directions, facets)
    with np.errstate(divide="ignore"):
        dist = np.where(proj > 1e-12, -offsets / proj, np.inf)
    return dist.min(axis=1)


def region_radius(alpha, beta, slope, rhs, a_min, a_max) -> np.ndarray:
    """Distance from the origin to the boundary of the fitted region along each direction."""
    c, s = UNIT[:, 0], UNIT[:, 1]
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
    points = region[:, None] * UNIT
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
    cos = UNIT[:, 0]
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
    forward = int(np.argmin(np.abs(DIRECTIONS)))
    backward = int(np.argmin(np.abs(np.abs(DIRECTIONS) - np.pi)))
    left = int(np.argmin(np.abs(DIRECTIONS - np.pi / 2)))
    right = int(np.argmin(np.abs(DIRECTIONS + np.pi / 2)))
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
