"""Reference paths: chains of G1-continuous segments or smoothed point lists.

A :class:`ReferencePath` is stored as dense samples of arc length s (m), position (m),
heading (rad, unwrapped, counter-clockwise from +X) and signed curvature (1/m, positive
turning left), computed from each segment's exact geometry; queries interpolate between
samples ``spacing`` apart (0.05 m by default: position error below 1e-4 m on a 10 m radius).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import splev, splprep
from scipy.spatial import cKDTree

logger = logging.getLogger(__name__)


class PathError(ValueError):
    """A path that cannot be built; the message says which segment or point is wrong."""


@dataclass(frozen=True)
class Straight:
    """A straight line of ``length`` m."""

    length: float  # m


@dataclass(frozen=True)
class Arc:
    """A circular arc of ``radius`` m turning by ``angle`` rad (positive turns left)."""

    radius: float  # m
    angle: float  # rad


@dataclass(frozen=True)
class BezierTurn:
    """A turn by ``angle`` rad drawn as a symmetric cubic Bezier with the given chord.

    The end tangents follow the headings before and after the turn (G1 joins); the inner
    control points sit at the distance that makes a cubic match a circular arc of the same
    turn, ``d = chord * (2/3) tan(angle/4) / sin(angle/2)``, so curvature stays smooth inside.
    """

    angle: float  # rad, positive turns left
    chord: float  # m, distance between the turn's end points


Segment = Straight | Arc | BezierTurn


def _unit(angle):
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def _validate(segment: Segment, index: int) -> None:
    where = f"segment {index}"
    if isinstance(segment, Straight):
        if not segment.length > 0:
            raise PathError(f"{where}: straight length must be > 0, got {segment.length}")
    elif isinstance(segment, Arc):
        if not segment.radius > 0:
            raise PathError(f"{where}: radius must be > 0, got {segment.radius}")
        if segment.angle == 0 or not np.isfinite(segment.angle):
            raise PathError(f"{where}: arc angle must be non-zero, got {segment.angle}")
    elif isinstance(segment, BezierTurn):
        if not segment.chord > 0:
            raise PathError(f"{where}: bezier chord length must be > 0, got {segment.chord}")
        if segment.angle == 0 or not abs(segment.angle) < np.pi * 0.999:
            raise PathError(
                f"{where}: bezier angle must be non-zero and below 180 deg, got {np.degrees(segment.angle):.1f} deg"
            )
    else:
        raise PathError(f"{where}: unknown segment type {type(segment).__name__}")


def _sample_segment(segment: Segment, start: np.ndarray, heading: float, spacing: float):
    """Samples (s (n,), xy (n, 2), heading (n,), curvature (n,)) of one segment from its start."""
    if isinstance(segment, Straight):
        s = np.linspace(0.0, segment.length, max(int(np.ceil(segment.length / spacing)), 1) + 1)
        xy = start + s[:, None] * _unit(heading)
        return s, xy, np.full_like(s, heading), np.zeros_like(s)
    if isinstance(segment, Arc):
        length = segment.radius * abs(segment.angle)
        s = np.linspace(0.0, length, max(int(np.ceil(length / spacing)), 1) + 1)
        turn = np.sign(segment.angle)
        centre = start + segment.radius * turn * _unit(heading + np.pi / 2)
        h = heading + turn * s / segment.radius
        xy = centre - segment.radius * turn * _unit(h + np.pi / 2)
        return s, xy, h, np.full_like(s, turn / segment.radius)
    # Cubic Bezier: integrate |B'(t)| on a fine grid, then resample at uniform arc length.
    angle, chord = segment.angle, segment.chord
    d = chord * (2.0 / 3.0) * np.tan(abs(angle) / 4) / np.sin(abs(angle) / 2)
    p0 = start
    p3 = start + chord * _unit(heading + angle / 2)
    p1 = p0 + d * _unit(heading)
    p2 = p3 - d * _unit(heading + angle)
    t = np.linspace(0.0, 1.0, 20001)[:, None]
    d1 = 3 * ((1 - t) ** 2 * (p1 - p0) + 2 * (1 - t) * t * (p2 - p1) + t**2 * (p3 - p2))
    speed = np.hypot(d1[:, 0], d1[:, 1])
    s_fine = np.concatenate([[0.0], np.cumsum((speed[1:] + speed[:-1]) / 2 * np.diff(t[:, 0]))])
    s = np.linspace(0.0, s_fine[-1], max(int(np.ceil(s_fine[-1] / spacing)), 1) + 1)
    tu = np.interp(s, s_fine, t[:, 0])[:, None]
    xy = (1 - tu) ** 3 * p0 + 3 * (1 - tu) ** 2 * tu * p1 + 3 * (1 - tu) * tu**2 * p2 + tu**3 * p3
    b1 = 3 * ((1 - tu) ** 2 * (p1 - p0) + 2 * (1 - tu) * tu * (p2 - p1) + tu**2 * (p3 - p2))
    b2 = 6 * ((1 - tu) * (p2 - 2 * p1 + p0) + tu * (p3 - 2 * p2 + p1))
    cross = b1[:, 0] * b2[:, 1] - b1[:, 1] * b2[:, 0]
    curvature = cross / np.hypot(b1[:, 0], b1[:, 1]) ** 3
    h = heading + np.unwrap(np.angle(np.exp(1j * (np.arctan2(b1[:, 1], b1[:, 0]) - heading))))
    return s, xy, h, curvature


def _spline_arc_length(pts: np.ndarray, chord: np.ndarray, smoothing: float, spacing: float):
    """A parametric cubic spline through ``pts`` (n, 2) over the chord length ``chord`` (n,),
    and its arc length ``s_fine`` at the parameters ``u_fine``: (tck, s_fine, u_fine)."""
    tck, _ = splprep([pts[:, 0], pts[:, 1]], u=chord, s=smoothing, k=3)
    u_fine = np.linspace(0.0, chord[-1], max(int(chord[-1] / spacing) * 4, 200))
    dx, dy = splev(u_fine, tck, der=1)
    seg = np.hypot(dx, dy)
    s_fine = np.concatenate([[0.0], np.cumsum((seg[1:] + seg[:-1]) / 2 * np.diff(u_fine))])
    return tck, s_fine, u_fine


class ReferencePath:
    """A planar reference path sampled densely in arc length (see module docstring).

    Arrays: ``s`` (n,) m from 0, ``xy`` (n, 2) m, ``heading`` (n,) rad unwrapped,
    ``curvature`` (n,) 1/m. Build with :meth:`from_segments` or :meth:`from_points`.
    """

    def __init__(self, s: np.ndarray, xy: np.ndarray, heading: np.ndarray, curvature: np.ndarray):
        self.s = np.asarray(s, dtype=float)
        self.xy = np.asarray(xy, dtype=float)
        self.heading = np.asarray(heading, dtype=float)
        self.curvature = np.asarray(curvature, dtype=float)
        if self.s.ndim != 1 or len(self.s) < 2 or self.xy.shape != (len(self.s), 2):
            raise PathError("a path needs at least two samples with matching s and xy arrays")
        if np.any(np.diff(self.s) <= 0):
            raise PathError("path arc length must increase strictly")
        self._tree = cKDTree(self.xy)
        # (n, 4) [X, Y, heading, curvature] per sample: one interpolation for all of _frame's
        self._frame_rows = np.column_stack([self.xy, self.heading, self.curvature])

    @classmethod
    def from_segments(
        cls,
        segments: list[Segment] | tuple[Segment, ...],
        start_xy: tuple[float, float] = (0.0, 0.0),
        start_heading: float = 0.0,
        spacing: float = 0.05,
    ) -> ReferencePath:
        """Chain segments end to end; every join is G1 (position and heading continuous)."""
        if not segments:
            raise PathError("a path needs at least one segment")
        pieces_s, pieces_xy, pieces_h, pieces_k = [], [], [], []
        position, heading, offset = np.asarray(start_xy, dtype=float), float(start_heading), 0.0
        for index, segment in enumerate(segments, start=1):
            _validate(segment, index)
            s, xy, h, k = _sample_segment(segment, position, heading, spacing)
            keep = slice(1, None) if pieces_s else slice(None)
            pieces_s.append(s[keep] + offset)
            pieces_xy.append(xy[keep])
            pieces_h.append(h[keep])
            pieces_k.append(k[keep])
            position, heading, offset = xy[-1], float(h[-1]), offset + s[-1]
        return cls(
            np.concatenate(pieces_s),
            np.concatenate(pieces_xy),
            np.concatenate(pieces_h),
            np.concatenate(pieces_k),
        )

    @classmethod
    def from_points(
        cls, points, smoothing: float | None = None, spacing: float = 0.05
    ) -> ReferencePath:
        """A smoothing cubic spline through densely sampled points (m, shape (n, 2)).

        ``smoothing`` is scipy's ``splprep`` ``s`` (default: n * 1e-4, about 1 cm RMS).
        Raises :class:`PathError` for fewer than 4 points, repeated consecutive points,
        non-finite values, a path that folds back on itself (a turn above 120 degrees
        between consecutive point pairs) or a spline more than twice as long as the points.
        """
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise PathError(f"points must be a list of [x, y] pairs, got shape {pts.shape}")
        if len(pts) < 4:
            raise PathError(f"points: need at least 4 points, got {len(pts)}")
        if not np.all(np.isfinite(pts)):
            raise PathError("points: every coordinate must be finite")
        steps = np.diff(pts, axis=0)
        lengths = np.hypot(steps[:, 0], steps[:, 1])
        repeated = np.flatnonzero(lengths < 1e-9)
        if repeated.size:
            raise PathError(
                f"points: point {repeated[0] + 1} repeats point {repeated[0]} (0-based)"
            )
        directions = np.arctan2(steps[:, 1], steps[:, 0])
        turns = np.abs(np.angle(np.exp(1j * np.diff(directions))))
        folds = np.flatnonzero(turns > np.radians(120))
        if folds.size:
            raise PathError(
                f"points: the path folds back at point {folds[0] + 1} (0-based), turning {np.degrees(turns[folds[0]]):.0f} deg"
            )
        chord = np.concatenate([[0.0], np.cumsum(lengths)])
        requested = len(pts) * 1e-4 if smoothing is None else smoothing
        tck, s_fine, u_fine = _spline_arc_length(pts, chord, requested, spacing)
        if s_fine[-1] > 2.0 * chord[-1] + 1.0 and requested > 0:
            # FITPACK's smoothing spline can come back degenerate without an error (seen:
            # 45 000 km for 35 m of points); the interpolating spline through them cannot.
            logger.info(
                "points: the smoothing spline is %.0f m long for %.0f m of points; interpolating",
                s_fine[-1],
                chord[-1],
            )
            tck, s_fine, u_fine = _spline_arc_length(pts, chord, 0.0, spacing)
        if s_fine[-1] > 2.0 * chord[-1] + 1.0:
            raise PathError(
                f"points: the spline is {s_fine[-1]:.0f} m long for {chord[-1]:.0f} m of points "
                "(it oscillates: points too close or reversing); space them more evenly"
            )
        s = np.linspace(0.0, s_fine[-1], max(int(np.ceil(s_fine[-1] / spacing)), 1) + 1)
        u = np.interp(s, s_fine, u_fine)
        x, y = splev(u, tck)
        dx, dy = splev(u, tck, der=1)
        ddx, ddy = splev(u, tck, der=2)
        curvature = (dx * ddy - dy * ddx) / np.hypot(dx, dy) ** 3
        return cls(s, np.column_stack([x, y]), np.unwrap(np.arctan2(dy, dx)), curvature)

    @property
    def length(self) -> float:
        """Total arc length, m."""
        return float(self.s[-1])

    def _clip(self, s):
        return np.clip(np.asarray(s, dtype=float), 0.0, self.length)

    def position(self, s) -> np.ndarray:
        """Position at arc length s (any shape, clipped to [0, length]): shape s.shape + (2,), m."""
        s = self._clip(s)
        return np.stack(
            [np.interp(s, self.s, self.xy[:, 0]), np.interp(s, self.s, self.xy[:, 1])], axis=-1
        )

    def heading_at(self, s) -> np.ndarray:
        """Heading at s, rad (unwrapped, continuous along the path)."""
        return np.interp(self._clip(s), self.s, self.heading)

    def curvature_at(self, s) -> np.ndarray:
        """Signed curvature at s, 1/m (positive turning left)."""
        return np.interp(self._clip(s), self.s, self.curvature)

    def max_abs_curvature(self, s_start: float, s_end: float) -> float:
        """max |curvature| over [s_start, s_end] (samples inside plus both ends), 1/m."""
        lo, hi = sorted((float(s_start), float(s_end)))
        first, last = np.searchsorted(self.s, lo, side="left"), np.searchsorted(self.s, hi, "right")
        ends = np.abs(self.curvature_at(np.array([lo, hi])))
        return float(max(np.max(np.abs(self.curvature[first:last]), initial=0.0), ends.max()))

    def project(self, xy, s_hint=None, window: float = 25.0) -> tuple[np.ndarray, np.ndarray]:
        """Closest point of the path to each query point.

        xy: (2,) or (n, 2), m. s_hint: None for a global search, or the expected arc length
        (scalar or (n,)): the search is restricted to [s_hint - window, s_hint + window], so it
        stays on the right branch where the path comes back near itself.
        Returns (s, lateral_error): arc length of the closest point (m) and the signed
        distance from the path, positive to the left of the path's direction (m).
        """
        pts = np.atleast_2d(np.asarray(xy, dtype=float))
        if pts.shape[-1] != 2 or not np.all(np.isfinite(pts)):
            raise ValueError(
                f"project: points must be finite (n, 2) arrays, got {np.asarray(xy)!r}"
            )
        if s_hint is None:
            _, nearest = self._tree.query(pts)
        else:
            nearest = self._nearest_in_window(pts, s_hint, window)
        # the closest point lies on a segment next to the nearest sample (0.05 m apart)
        lo_idx = np.maximum(nearest - 2, 0)
        hi_idx = np.minimum(nearest + 2, len(self.s) - 1)
        s_out = np.empty(len(pts))
        e_out = np.empty(len(pts))
        for i, p in enumerate(pts):
            a = self.xy[lo_idx[i] : hi_idx[i]]
            b = self.xy[lo_idx[i] + 1 : hi_idx[i] + 1]
            ab = b - a
            t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
            foot = a + t[:, None] * ab
            dist = np.hypot(*(p - foot).T)
            j = int(np.argmin(dist))
            k = lo_idx[i] + j
            s_out[i] = self.s[k] + t[j] * (self.s[k + 1] - self.s[k])
        # Newton steps on (p - position(s)) . tangent(s) = 0 against the interpolated heading
        # and curvature: removes the polyline's discretization error (mm at 0.05 m spacing).
        for _ in range(2):
            foot, h, kappa = self._frame(s_out)
            tangent = np.column_stack([np.cos(h), np.sin(h)])
            offset = pts - foot
            along = np.einsum("ij,ij->i", offset, tangent)
            e_out = tangent[:, 0] * offset[:, 1] - tangent[:, 1] * offset[:, 0]
            s_out = np.clip(s_out + along / np.maximum(1.0 - kappa * e_out, 0.1), 0.0, self.length)
        foot, h, _ = self._frame(s_out)
        offset = pts - foot
        e_out = np.cos(h) * offset[:, 1] - np.sin(h) * offset[:, 0]
        if np.ndim(xy) == 1:
            return s_out[0], e_out[0]
        return s_out, e_out

    def _nearest_in_window(self, pts: np.ndarray, s_hint, window: float) -> np.ndarray:
        """(n,) index of the path sample nearest to each point (n, 2) among the samples
        within ``window`` m of its arc-length hint (a scalar or (n,), m)."""
        hints = np.broadcast_to(np.asarray(s_hint, dtype=float), (len(pts),))
        lo_idx = np.searchsorted(self.s, hints - window, side="left").clip(0, len(self.s) - 2)
        hi_idx = np.searchsorted(self.s, hints + window, side="right").clip(1, len(self.s) - 1)
        nearest = np.empty(len(pts), dtype=int)
        for i, p in enumerate(pts):
            offset = self.xy[lo_idx[i] : hi_idx[i] + 1] - p
            nearest[i] = lo_idx[i] + int(np.argmin(np.einsum("ij,ij->i", offset, offset)))
        return nearest

    def _frame(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position (..., 2), heading (...) and curvature (...) at arc lengths s (...) inside
        [0, length], m, interpolated between samples as :meth:`position`, :meth:`heading_at` and
        :meth:`curvature_at` do, with one search for all three."""
        i = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, len(self.s) - 2)
        w = (s - self.s[i]) / (self.s[i + 1] - self.s[i])
        start = self._frame_rows[i]
        rows = start + w[..., None] * (self._frame_rows[i + 1] - start)
        return rows[..., :2], rows[..., 2], rows[..., 3]

    def extended_offset_point(self, s, lateral=0.0) -> np.ndarray:
        """:meth:`offset_point` with the path continued straight beyond both ends (along its
        first and last headings), (..., 2) m: where a horizon or an obstacle moving along the
        path goes past the path's end."""
        s = np.asarray(s, dtype=float)
        inside = np.clip(s, 0.0, self.length)
        foot, heading, _ = self._frame(inside)
        tangent = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
        normal = np.stack([-tangent[..., 1], tangent[..., 0]], axis=-1)
        across = np.asarray(lateral, dtype=float)[..., None]
        return foot + across * normal + (s - inside)[..., None] * tangent

    def offset_point(self, s, lateral) -> np.ndarray:
        """The point at arc length s shifted by ``lateral`` m to the left of the path, (..., 2)."""
        foot, h, _ = self._frame(self._clip(s))
        normal = np.stack([-np.sin(h), np.cos(h)], axis=-1)
        return foot + np.asarray(lateral, dtype=float)[..., None] * normal


def paper_path(spacing: float = 0.05) -> ReferencePath:
    """The reference path of the paper's section V (Fig. 6).

    60 m straight, half circle R = 20 m, 200 m straight, 135 deg Bezier turn, 100 m straight,
    half circle R = 10 m, -135 deg Bezier turn. The paper does not give the Bezier chords; we
    take 40 m for both, which draws each turn close to a 21.6 m circular arc, between the
    two half circles' radii.
    """
    return ReferencePath.from_segments(PAPER_SEGMENTS, spacing=spacing)


PAPER_SEGMENTS: tuple[Segment, ...] = (
    Straight(60.0),
    Arc(20.0, np.pi),
    Straight(200.0),
    BezierTurn(np.radians(135.0), 40.0),
    Straight(100.0),
    Arc(10.0, np.pi),
    BezierTurn(np.radians(-135.0), 40.0),
)
