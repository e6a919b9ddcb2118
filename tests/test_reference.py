"""The reference fits: the precomputed least-squares operator against scipy's own fit."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.interpolate import make_lsq_spline

from nearlimit.reference import fit_spline, fit_spline_uniform


@given(
    samples=st.integers(60, 700),
    pieces=st.integers(1, 48),
    start=st.floats(-5.0, 200.0),
    length=st.floats(5.0, 180.0),
    seed=st.integers(0, 2**16),
)
def test_uniform_fit_is_scipys_least_squares_spline(samples, pieces, start, length, seed):
    """On an equally spaced grid the operator fit is scipy's make_lsq_spline of each column:
    the same values and derivatives everywhere on the window (a fit from a wrong operator, a
    wrong unit-to-metre scaling or a column mix-up is off by far more than 1e-8)."""
    sigma = np.linspace(start, start + length, samples)
    values = np.random.default_rng(seed).normal(size=(samples, 2)).cumsum(axis=0)
    breaks = np.linspace(sigma[0], sigma[-1], pieces + 1)
    knots = np.concatenate([[sigma[0]] * 3, breaks, [sigma[-1]] * 3])
    check = np.linspace(sigma[0], sigma[-1], 997)
    for column, fit in enumerate(fit_spline_uniform(sigma[0], sigma[-1], values, pieces)):
        scipy_fit = make_lsq_spline(sigma, values[:, column], knots, k=3)
        scale = 1.0 + np.abs(values[:, column]).max()
        for derivative in (0, 1, 2):
            np.testing.assert_allclose(
                fit(check, derivative),
                scipy_fit(check, nu=derivative),
                atol=1e-8 * scale * max(1.0, pieces / length) ** derivative,
            )


def test_uniform_fit_matches_the_general_fit_piece_by_piece():
    """Same knots and coefficients as :func:`fit_spline` on the same grid."""
    sigma = np.linspace(-2.0, 71.5, 295)
    values = np.column_stack([np.sin(sigma / 7.0) * 30.0, (sigma + 2.0) ** 1.5 / 10.0])
    uniform = fit_spline_uniform(sigma[0], sigma[-1], values, 48)
    for column in range(2):
        general = fit_spline(sigma, values[:, column], 48)
        np.testing.assert_allclose(uniform[column].knots, general.knots, atol=1e-12)
        np.testing.assert_allclose(uniform[column].coeffs, general.coeffs, rtol=1e-9, atol=1e-9)


def test_uniform_fit_needs_enough_samples():
    with pytest.raises(ValueError, match=r"with n >= 51 samples"):
        fit_spline_uniform(0.0, 10.0, np.zeros((40, 2)), 48)


@given(seed=st.integers(0, 2**16), pieces=st.integers(1, 48))
def test_value_and_slope_in_one_pass_are_the_fit_and_its_derivative(seed, pieces):
    """with_slope is the value and the first derivative, including beyond both ends."""
    rng = np.random.default_rng(seed)
    sigma = np.linspace(-3.0, 90.0, 400)
    fit = fit_spline(sigma, rng.normal(size=400).cumsum(), pieces)
    check = rng.uniform(-10.0, 100.0, (7, 5))
    value, slope = fit.with_slope(check)
    np.testing.assert_allclose(value, fit(check), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(slope, fit(check, 1), rtol=1e-12, atol=1e-9)
