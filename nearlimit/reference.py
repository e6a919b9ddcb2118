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

import numpy as np
from scipy.interpolate import PPoly, make_lsq_spline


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
    breaks = np.linspace(start, end, pieces + 1)
    k = 3
    t = np.concatenate([[start] * k, breaks, [end] * k])
    spline = make_lsq_spline(sigma, values, t, k=k)
    pp = PPoly.from_spline(spline)
    keep = np.flatnonzero(np.diff(pp.x) > 0)
    coeffs = pp.c[::-1, keep].T  # scipy stores highest order first
    return PiecewisePolynomial(np.concatenate([pp.x[keep], [pp.x[keep[-1] + 1]]]), coeffs)
