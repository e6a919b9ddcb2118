"""Piecewise polynomials in the relative arc length sigma: the planners' reference p_X, p_Y.

The paper fits one fifth-order polynomial per coordinate over the horizon (Algorithm 1).
On the paper's path that single polynomial misses the path by 0.2 m at 10 m/s and by metres
at 30 m/s wherever a window holds a straight and a hairpin (measured, README "Reference
fits"), so the request can instead carry a cubic least-squares spline with knots a few
metres apart (a fixed number of pieces over the window). Both are a
:class:`PiecewisePolynomial`: the paper's fit is the one-piece case.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.interpolate import BSpline, PPoly, make_lsq_spline

_SPLINE_DEGREE = 3  # cubic, C2


@dataclass(frozen=True)
class PiecewisePolynomial:
    """p(sigma) = sum_k coeffs[j, k] (sigma - knots[j])^k on [knots[j], knots[j+1]].

    knots: (n + 1,) increasing, m; coeffs: (n, order + 1), lowest order first. Outside
    [knots[0], knots[-1]] the first or last piece is extrapolated.
    """

    knots: np.ndarray
    coeffs: np.ndarray

    def __post_init__(self):
        knots = np.array(self.knots, dtype=float)
        coeffs = np.atleast_2d(np.array(self.coeffs, dtype=float))
        if knots.ndim != 1 or len(knots) != coeffs.shape[0] + 1 or np.any(np.diff(knots) <= 0):
            raise ValueError(
                f"knots {knots.shape} must increase and number pieces + 1 ({coeffs.shape[0]} pieces)"
            )
        knots.flags.writeable = False
        coeffs.flags.writeable = False
        object.__setattr__(self, "knots", knots)
        object.__setattr__(self, "coeffs", coeffs)

    @property
    def pieces(self) -> int:
        return self.coeffs.shape[0]

    @property
    def order(self) -> int:
        return self.coeffs.shape[1] - 1

    def piece_index(self, sigma) -> np.ndarray:
        """Index of the piece holding each sigma (extrapolating at both ends)."""
        return np.clip(np.searchsorted(self.knots, sigma, side="right") - 1, 0, self.pieces - 1)

    def __call__(self, sigma, derivative: int = 0):
        """p or its ``derivative``-th derivative at sigma (any shape), numpy."""
        sigma = np.asarray(sigma, dtype=float)
        j = self.piece_index(sigma)
        u = sigma - self.knots[j]
        c = self.coeffs[j]
        result = np.zeros_like(u)
        for k in range(self.order, derivative - 1, -1):
            factor = np.prod(np.arange(k - derivative + 1, k + 1)) if derivative else 1.0
            result = result * u + factor * c[..., k]
        return result

    @classmethod
    def polynomial(cls, coeffs_lowest_first, start: float, end: float) -> PiecewisePolynomial:
        """One piece on [start, end] in the variable (sigma - start)."""
        return cls(np.array([start, end]), np.asarray(coeffs_lowest_first, dtype=float)[None, :])


def fit_polynomial(sigma: np.ndarray, values: np.ndarray, order: int) -> PiecewisePolynomial:
    """Least-squares polynomial of ``order`` in (sigma - sigma[0]) (paper Algorithm 1, fitpolynom)."""
    start = float(sigma[0])
    coeffs = np.polynomial.polynomial.polyfit(sigma - start, values, order)
    return PiecewisePolynomial.polynomial(coeffs, start, float(sigma[-1]))


def fit_spline(sigma: np.ndarray, values: np.ndarray, pieces: int) -> PiecewisePolynomial:
    """Least-squares cubic spline (C2) of ``pieces`` equal pieces over [sigma[0], sigma[-1]].

    A fixed piece count keeps the planners' parameter vectors one size at every speed.
    """
    start, end = float(sigma[0]), float(sigma[-1])
    spline = make_lsq_spline(sigma, values, _clamped_knots(start, end, pieces), k=_SPLINE_DEGREE)
    return _piecewise(PPoly.from_spline(spline))


def fit_spline_uniform(
    start: float, end: float, values: np.ndarray, pieces: int
) -> tuple[PiecewisePolynomial, ...]:
    """:func:`fit_spline` of each column of ``values`` (n, m), sampled at n equally spaced
    sigma from ``start`` to ``end`` (m): m piecewise polynomials, the same fits.

    The least-squares fit is linear in the samples, so on an equally spaced grid it is one
    operator per (n, pieces), computed once (:func:`_uniform_fit_operator`, in the grid's unit
    variable u = (sigma - start) / (end - start)) and applied as a matrix product; the
    coefficient of (sigma - knot)^k is the unit one divided by (end - start)^k.
    """
    values = np.asarray(values, dtype=float)
    if values.ndim != 2 or values.shape[0] < pieces + _SPLINE_DEGREE:
        raise ValueError(
            f"a {pieces}-piece cubic spline needs (n, m) values with n >= {pieces + _SPLINE_DEGREE}"
            f" samples, got shape {values.shape}"
        )
    length = float(end - start)
    unit_coeffs = _uniform_fit_operator(values.shape[0], pieces) @ values  # (pieces * 4, m)
    scale = length ** -np.arange(_SPLINE_DEGREE + 1)
    knots = start + length * np.linspace(0.0, 1.0, pieces + 1)
    return tuple(
        PiecewisePolynomial(knots, unit_coeffs[:, column].reshape(pieces, -1) * scale)
        for column in range(values.shape[1])
    )


def _clamped_knots(start: float, end: float, pieces: int) -> np.ndarray:
    """The B-spline knot vector of ``pieces`` equal pieces on [start, end], ends repeated."""
    breaks = np.linspace(start, end, pieces + 1)
    return np.concatenate([[start] * _SPLINE_DEGREE, breaks, [end] * _SPLINE_DEGREE])


def _piecewise(pp: PPoly) -> PiecewisePolynomial:
    """scipy's piecewise polynomial (highest order first, empty end pieces) as ours."""
    keep = np.flatnonzero(np.diff(pp.x) > 0)
    coeffs = pp.c[::-1, keep].T
    return PiecewisePolynomial(np.concatenate([pp.x[keep], [pp.x[keep[-1] + 1]]]), coeffs)


@lru_cache(maxsize=256)
def _uniform_fit_operator(samples: int, pieces: int) -> np.ndarray:
    """(pieces * 4, samples): equally spaced samples on [0, 1] to the least-squares cubic
    spline's piece coefficients (piece-major, lowest order first) in u on [0, 1].

    The pseudo-inverse of the B-spline design matrix gives the B-spline coefficients; each
    B-spline basis function converted to pieces (``PPoly.from_spline``) gives their map to
    the piece coefficients. Read-only: it is shared by every caller."""
    u = np.linspace(0.0, 1.0, samples)
    knots = _clamped_knots(0.0, 1.0, pieces)
    design = BSpline.design_matrix(u, knots, _SPLINE_DEGREE).toarray()
    basis = np.eye(design.shape[1])
    to_pieces = np.column_stack(
        [
            _piecewise(PPoly.from_spline(BSpline(knots, b, _SPLINE_DEGREE))).coeffs.ravel()
            for b in basis
        ]
    )
    operator = to_pieces @ np.linalg.pinv(design)
    operator.flags.writeable = False
    return operator
