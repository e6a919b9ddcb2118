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
from scipy.linalg import cho_solve_banded, cholesky_banded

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

    def with_slope(self, sigma) -> tuple[np.ndarray, np.ndarray]:
        """(p, dp/dsigma) at sigma (any shape), one piece search and one Horner pass for
        both: the values of ``self(sigma)`` and ``self(sigma, 1)``."""
        sigma = np.asarray(sigma, dtype=float)
        j = self.piece_index(sigma)
        u = sigma - self.knots[j]
        c = self.coeffs[j]
        value, slope = c[..., self.order], np.zeros_like(u)
        for k in range(self.order - 1, -1, -1):
            slope = slope * u + value
            value = value * u + c[..., k]
        return value, slope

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

    On an equally spaced grid everything but the samples is fixed per (n, pieces) and
    computed once per sample count (:func:`_uniform_fit`, in the grid's unit variable u = (sigma - start) /
    (end - start)): each sample's four B-splines, the banded Cholesky factor of the normal
    equations B^T B c = B^T y, and the map from B-spline coefficients to piece coefficients.
    A fit is then B^T y (sums in a fixed order), two banded triangular solves and one small
    product; the coefficient of (sigma - knot)^k is the unit one divided by (end - start)^k.
    Nothing goes through a multithreaded BLAS product, so the fit is the same to the bit in a
    sweep worker limited to one thread and in a process with several.
    """
    values = np.asarray(values, dtype=float)
    if values.ndim != 2 or values.shape[0] < pieces + _SPLINE_DEGREE:
        raise ValueError(
            f"a {pieces}-piece cubic spline needs (n, m) values with n >= {pieces + _SPLINE_DEGREE}"
            f" samples, got shape {values.shape}"
        )
    fit = _uniform_fit(values.shape[0], pieces)
    columns = values.shape[1]
    basis_count = pieces + _SPLINE_DEGREE
    # B^T y of every column in one sum: column c's sums land at c * basis_count + basis index.
    slots = (fit.basis_index[None, :] + basis_count * np.arange(columns)[:, None]).ravel()
    products = fit.weights.ravel()[None, :] * np.repeat(values.T, _SPLINE_DEGREE + 1, axis=1)
    rhs = np.bincount(slots, products.ravel(), basis_count * columns).reshape(columns, -1).T
    bspline = cho_solve_banded((fit.normal_factor, False), rhs, check_finite=False)
    windows = bspline[np.arange(pieces)[:, None] + np.arange(_SPLINE_DEGREE + 1)]
    unit_coeffs = np.einsum("jkr,jrm->jkm", fit.piece_maps, windows)  # (pieces, 4, m)
    length = float(end - start)
    scale = length ** -np.arange(_SPLINE_DEGREE + 1)
    knots = start + length * np.linspace(0.0, 1.0, pieces + 1)
    return tuple(
        PiecewisePolynomial(knots, unit_coeffs[:, :, column] * scale) for column in range(columns)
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


@dataclass(frozen=True)
class _UniformFit:
    """What a least-squares cubic spline on n equally spaced samples of [0, 1] needs besides
    the samples (:func:`fit_spline_uniform`)."""

    basis_index: np.ndarray  # (n * 4,) the B-splines each sample touches, four in a row
    weights: np.ndarray  # (n, 4) their values at the sample
    normal_factor: np.ndarray  # (4, pieces + 3) upper banded Cholesky factor of B^T B
    piece_maps: np.ndarray  # (pieces, 4, 4) [j, k, r]: piece j's coefficient of u^k per unit
    # coefficient of B-spline j + r (the only four B-splines non-zero on piece j)


@lru_cache(maxsize=1024)
def _uniform_fit(samples: int, pieces: int) -> _UniformFit:
    """The :class:`_UniformFit` of ``samples`` points and ``pieces`` pieces (computed once
    per sample count, about 0.3 ms: the horizon's count changes with the speed)."""
    knots = _clamped_knots(0.0, 1.0, pieces)
    design = BSpline.design_matrix(np.linspace(0.0, 1.0, samples), knots, _SPLINE_DEGREE)
    width = _SPLINE_DEGREE + 1  # non-zero B-splines per sample, consecutive
    normal = (design.T @ design).toarray()
    banded = np.zeros((width, normal.shape[0]))
    for offset in range(width):  # upper form: banded[degree - offset, j] = normal[j - offset, j]
        banded[_SPLINE_DEGREE - offset, offset:] = np.diagonal(normal, offset)
    return _UniformFit(
        design.indices.astype(np.intp),
        design.data.reshape(samples, width),
        cholesky_banded(banded),
        _piece_maps(pieces),
    )


@lru_cache(maxsize=16)
def _piece_maps(pieces: int) -> np.ndarray:
    """(pieces, 4, 4) :attr:`_UniformFit.piece_maps`: each B-spline basis function of the
    unit interval converted to pieces (``PPoly.from_spline``) gives its share of the piece
    coefficients. Read-only: it is shared by every fit."""
    knots = _clamped_knots(0.0, 1.0, pieces)
    width = _SPLINE_DEGREE + 1
    each_basis = np.stack(
        [
            _piecewise(PPoly.from_spline(BSpline(knots, b, _SPLINE_DEGREE))).coeffs
            for b in np.eye(pieces + _SPLINE_DEGREE)
        ],
        axis=-1,
    )  # (pieces, 4, pieces + 3)
    maps = np.stack([each_basis[j, :, j : j + width] for j in range(pieces)])
    maps.flags.writeable = False
    return maps
