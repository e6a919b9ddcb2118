"""Circle obstacles and the bounding parabolas of the paper's Fig. 5 (fig:parabola).

A parabola ``p_o(X, Y) <= 0`` describes where the car's centre of mass may be. In the frame
of the obstacle (origin at its centre, xi along the path tangent there, eta along the
left normal), with ``side`` = +1 when the car passes on the left and -1 on the right:

    p_o = eta_v - side * eta - a * xi^2

The region p_o > 0 holds the obstacle and opens away from the passing side. The vertex
``eta_v`` and the width ``a`` are chosen so that the parabola contains the obstacle circle
grown by the car's footprint (the Minkowski sum with the car's rectangle turned by up to
``heading_tolerance`` from the path tangent) plus a safety distance: as long as the CoM is
outside the parabola and the car's heading is within that tolerance of the path's, the car's
body does not touch the circle. The grown shape fits in a rectangle of half-sizes
(L_x, H_y); the parabola passes ``vertex_clearance`` above its top edge at xi = 0 and
through its top corners (+-L_x, H_y), so ``eta_v = H_y + vertex_clearance`` and
``a = vertex_clearance / L_x^2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nearlimit.car import CarGeometry
from nearlimit.path import ReferencePath


@dataclass(frozen=True)
class PathMotion:
    """Constant speed along a reference path at a fixed lateral offset (a car in its lane)."""

    path: ReferencePath
    s: float  # m, arc length at t = 0
    offset: float  # m, lateral offset from the path, positive left
    speed: float  # m/s, along the path (>= 0); past the path's end it goes on straight

    def centre_at(self, t) -> np.ndarray:
        """Centres at times t (s), shape t.shape + (2,), m."""
        s = self.s + self.speed * np.asarray(t, dtype=float)
        return self.path.extended_offset_point(s, self.offset)


@dataclass(frozen=True, eq=False)
class SampledMotion:
    """A trajectory sampled in time (a CommonRoad dynamic obstacle's predicted trajectory):
    the centre linear in time between samples, held at the first sample before it and at the
    last one after it. Compared by identity (it holds arrays)."""

    times: np.ndarray  # (n,) s, absolute, strictly increasing, n >= 2
    centres: np.ndarray  # (n, 2) m, ground frame

    def __post_init__(self) -> None:
        times = np.array(self.times, dtype=float)
        centres = np.array(self.centres, dtype=float)
        if times.ndim != 1 or len(times) < 2 or centres.shape != (len(times), 2):
            raise ValueError(
                f"a sampled motion needs n >= 2 times (n,) and centres (n, 2), got {times.shape} and {centres.shape}"
            )
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(centres))):
            raise ValueError("a sampled motion's times and centres must be finite")
        if np.any(np.diff(times) <= 0):
            raise ValueError("a sampled motion's times must increase strictly")
        times.setflags(write=False)
        centres.setflags(write=False)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "centres", centres)

    def centre_at(self, t) -> np.ndarray:
        """Centres at times t (s), shape t.shape + (2,), m."""
        t = np.asarray(t, dtype=float)
        x = np.interp(t, self.times, self.centres[:, 0])
        y = np.interp(t, self.times, self.centres[:, 1])
        return np.stack([x, y], axis=-1)


@dataclass(frozen=True)
class CircleObstacle:
    """A circular obstacle: static, moving at a constant ground-frame velocity (vx, vy),
    moving along a path (``along``) or along a sampled trajectory (``trajectory``); the
    last two then give the centre at every time. At most one kind of motion."""

    x: float  # m, centre at t = 0, ground frame
    y: float  # m
    radius: float  # m
    vx: float = 0.0  # m/s, ground-frame velocity
    vy: float = 0.0  # m/s
    along: PathMotion | None = None  # motion along a path (x, y are its centre at t = 0)
    trajectory: SampledMotion | None = None  # a sampled trajectory (x, y: its centre at t = 0)

    def __post_init__(self) -> None:
        kinds = (self.vx != 0.0 or self.vy != 0.0, self.along is not None)
        if sum(kinds) + (self.trajectory is not None) > 1:
            raise ValueError(
                "an obstacle moves one way: a velocity (vx, vy), along a path or along a "
                "sampled trajectory, not several"
            )

    @property
    def moving(self) -> bool:
        return (
            self.along is not None
            or self.trajectory is not None
            or self.vx != 0.0
            or self.vy != 0.0
        )

    def centre_at(self, t) -> np.ndarray:
        """Centres at times t (s, a float or an array), shape t.shape + (2,), m."""
        if self.along is not None:
            return self.along.centre_at(t)
        if self.trajectory is not None:
            return self.trajectory.centre_at(t)
        t = np.asarray(t, dtype=float)
        return np.stack([self.x + self.vx * t, self.y + self.vy * t], axis=-1)


_CAR = CarGeometry()  # the default car (nearlimit.car)


@dataclass(frozen=True)
class ParabolaMargins:
    """How much room a parabola leaves around its obstacle."""

    half_length: float = _CAR.half_length  # m, centre of gravity to the farther bumper
    half_width: float = _CAR.half_width  # m, half the car's width
    safety: float = 0.3  # m, extra distance kept from the circle
    heading_tolerance: float = 0.15  # rad, car heading error to the path the guarantee covers
    vertex_clearance: float = 0.5  # m, parabola vertex above the grown shape's top edge


@dataclass(frozen=True)
class Parabola:
    """p(X, Y) = c0 + c1 X + c2 Y + c3 X^2 + c4 X Y + c5 Y^2; p <= 0 is free space."""

    coefficients: tuple[float, float, float, float, float, float]
    centre: tuple[float, float]  # m, obstacle centre (the frame's origin)
    axis_heading: float  # rad, direction of xi (path tangent at the obstacle)
    side: int  # +1: pass on the left of the path, -1: on the right
    vertex_offset: float  # m, eta_v
    width_coefficient: float  # 1/m, a
    half_length: float = 0.0  # m, L_x: half length of the grown shape along the axis
    exit_width_coefficient: float | None = None  # 1/m, the width past the obstacle when the
    # approach was opened wider (:func:`widened`); None: the same as ``width_coefficient``

    def exit_side(self) -> Parabola:
        """The parabola a stage past the obstacle sees: the width it had before it was opened
        for the approach (a swerve back is not needed to pass; :mod:`nearlimit.swerve`)."""
        if self.exit_width_coefficient is None:
            return self
        return _parabola(
            self.centre,
            self.axis_heading,
            self.side,
            self.vertex_offset,
            self.exit_width_coefficient,
            self.half_length,
        )

    def __call__(self, x, y):
        """p(X, Y); works on floats, numpy arrays and CasADi symbols (plain arithmetic)."""
        c0, c1, c2, c3, c4, c5 = self.coefficients
        return c0 + c1 * x + c2 * y + c3 * x * x + c4 * x * y + c5 * y * y

    def local(self, xy) -> tuple[np.ndarray, np.ndarray]:
        """(xi, eta) of points (..., 2) in the obstacle frame, m."""
        d = np.asarray(xy, dtype=float) - np.asarray(self.centre)
        t = np.array([np.cos(self.axis_heading), np.sin(self.axis_heading)])
        n = np.array([-t[1], t[0]])
        return d @ t, d @ n

    def boundary(self, xi) -> np.ndarray:
        """Ground-frame points of the curve p = 0 at the given xi values, (n, 2)."""
        xi = np.asarray(xi, dtype=float)
        eta = self.side * (self.vertex_offset - self.width_coefficient * xi**2)
        t = np.array([np.cos(self.axis_heading), np.sin(self.axis_heading)])
        n = np.array([-t[1], t[0]])
        return np.asarray(self.centre) + xi[:, None] * t + eta[:, None] * n


def grown_half_sizes(radius: float, margins: ParabolaMargins) -> tuple[float, float]:
    """Half-sizes (L_x along the path, H_y across) of the box holding circle + footprint + safety."""
    c, s = np.cos(margins.heading_tolerance), np.sin(margins.heading_tolerance)
    along = margins.half_length * c + margins.half_width * s
    across = margins.half_width * c + margins.half_length * s
    grow = radius + margins.safety
    return along + grow, across + grow


def bounding_parabola(
    centre,
    radius: float,
    axis_heading: float,
    side: int,
    margins: ParabolaMargins = ParabolaMargins(),
) -> Parabola:
    """The parabola around a circle (see module docstring). side: +1 pass left, -1 pass right."""
    if side not in (1, -1):
        raise ValueError(f"side must be +1 (left) or -1 (right), got {side}")
    if not radius > 0:
        raise ValueError(f"obstacle radius must be > 0, got {radius}")
    half_x, half_y = grown_half_sizes(radius, margins)
    eta_v = half_y + margins.vertex_clearance
    a = margins.vertex_clearance / half_x**2
    return _parabola(
        (float(centre[0]), float(centre[1])),
        float(axis_heading),
        side,
        float(eta_v),
        float(a),
        float(half_x),
    )


def _parabola(
    centre: tuple[float, float],
    axis_heading: float,
    side: int,
    eta_v: float,
    a: float,
    half_length: float = 0.0,
    exit_a: float | None = None,
) -> Parabola:
    ox, oy = centre
    tx, ty = np.cos(axis_heading), np.sin(axis_heading)
    nx, ny = -ty, tx
    # p = eta_v - side (nx dX + ny dY) - a (tx dX + ty dY)^2 with dX = X - ox, dY = Y - oy.
    lin_x = -side * nx
    lin_y = -side * ny
    q_xx, q_xy, q_yy = -a * tx * tx, -2 * a * tx * ty, -a * ty * ty
    c0 = eta_v - lin_x * ox - lin_y * oy + q_xx * ox * ox + q_xy * ox * oy + q_yy * oy * oy
    c1 = lin_x - 2 * q_xx * ox - q_xy * oy
    c2 = lin_y - 2 * q_yy * oy - q_xy * ox
    coefficients = tuple(float(v) for v in (c0, c1, c2, q_xx, q_xy, q_yy))
    return Parabola(coefficients, centre, axis_heading, side, eta_v, a, half_length, exit_a)


def widened(parabola: Parabola, width_coefficient: float) -> Parabola:
    """The same parabola, no narrower than ``width_coefficient`` (1/m): a smaller ``a``
    opens it wider, so it still holds the grown shape (module docstring). It keeps its
    width before the opening as its :attr:`~Parabola.exit_width_coefficient`."""
    exit_a = parabola.exit_width_coefficient
    return _parabola(
        parabola.centre,
        parabola.axis_heading,
        parabola.side,
        parabola.vertex_offset,
        min(parabola.width_coefficient, float(width_coefficient)),
        parabola.half_length,
        parabola.width_coefficient if exit_a is None else exit_a,
    )


def passing_side(lateral_offset: float, curvature: float) -> int:
    """Side on which the car passes an obstacle, +1 left / -1 right.

    Rule: pass where the obstacle leaves more room to the path, i.e. opposite the side its
    centre sits on (an obstacle 0.5 m left of the path is passed on the right). An obstacle
    centred on the path is passed on the inside of the curve there (the shorter way), and on
    the left on a straight.
    """
    if abs(lateral_offset) > 1e-6:
        return -1 if lateral_offset > 0 else 1
    return -1 if curvature < -1e-9 else 1


@dataclass(frozen=True)
class PlacedObstacle:
    """An obstacle located on a reference path, with its parabola."""

    obstacle: CircleObstacle
    s: float  # m, arc length of the closest path point
    lateral_offset: float  # m, signed distance of the centre from the path (left positive)
    parabola: Parabola


def left_behind(
    obstacle: CircleObstacle,
    position,
    heading: float,
    times,
    margins: ParabolaMargins = ParabolaMargins(),
) -> bool:
    """Whether ``obstacle`` stays behind a car at ``position`` (2,) m heading ``heading`` rad
    and out of its reach at every time of ``times`` (s), even if the car stood there: its
    centre behind the line through the car's centre of gravity across the heading, and farther
    from it than the obstacle's radius, the car's half diagonal and the safety distance.
    (docs/design.md pitfall 47: such an obstacle's parabola would only push a car it can no
    longer meet.)"""
    centres = obstacle.centre_at(np.asarray(times, dtype=float)) - np.asarray(position)
    ahead = centres @ np.array([np.cos(heading), np.sin(heading)])
    reach = obstacle.radius + np.hypot(margins.half_length, margins.half_width) + margins.safety
    return bool(np.all(ahead < 0.0) and np.all(np.hypot(*centres.T) > reach))


def place_obstacle(
    obstacle: CircleObstacle,
    path: ReferencePath,
    margins: ParabolaMargins = ParabolaMargins(),
    s_hint=None,
    time: float = 0.0,
) -> PlacedObstacle:
    """Locate an obstacle on the path where it stands at ``time`` (s) and build its bounding
    parabola there (axis = path tangent). The placed obstacle keeps ``obstacle`` itself, whose
    :meth:`~CircleObstacle.centre_at` predicts it at any time."""
    centre = obstacle.centre_at(time)
    s, offset = path.project(centre, s_hint=s_hint)
    s, offset = float(s), float(offset)
    side = passing_side(offset, float(path.curvature_at(s)))
    parabola = bounding_parabola(
        (float(centre[0]), float(centre[1])),
        obstacle.radius,
        float(path.heading_at(s)),
        side,
        margins,
    )
    return PlacedObstacle(obstacle, s, offset, parabola)


def moved(parabola: Parabola, centre, axis_heading: float, side: int | None = None) -> Parabola:
    """The same parabola (vertex offset, width) around ``centre`` (2,) m with its axis at
    ``axis_heading`` rad, on ``side`` (default: its own): a moving obstacle's parabola at a
    later stage, or the other passing side."""
    return _parabola(
        (float(centre[0]), float(centre[1])),
        float(axis_heading),
        parabola.side if side is None else side,
        parabola.vertex_offset,
        parabola.width_coefficient,
        parabola.half_length,
        parabola.exit_width_coefficient,
    )


def footprint_clearance(
    xy, heading, half_length: float, half_width: float, centre, radius: float
) -> np.ndarray:
    """Distance from a car's footprint rectangle to a circle, m (negative = overlap).

    xy: (..., 2) CoM positions, heading: (...,) rad; the rectangle is centred on the CoM with
    half-sizes ``half_length`` x ``half_width``; centre (2,), radius in m. Exact: the distance
    from the circle's centre to the rectangle, minus the radius.
    """
    d = np.asarray(centre, dtype=float) - np.asarray(xy, dtype=float)
    h = np.asarray(heading, dtype=float)
    along = d[..., 0] * np.cos(h) + d[..., 1] * np.sin(h)
    across = -d[..., 0] * np.sin(h) + d[..., 1] * np.cos(h)
    out_x = np.maximum(np.abs(along) - half_length, 0.0)
    out_y = np.maximum(np.abs(across) - half_width, 0.0)
    outside = np.hypot(out_x, out_y)
    inside = np.minimum(np.maximum(np.abs(along) - half_length, np.abs(across) - half_width), 0.0)
    return outside + inside - radius
