"""Magic Formula tire against the book's closed forms (Pacejka 2006, 4.E9-4.E67)."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim.tire import combined_forces, cornering_stiffness, pure_lateral, pure_longitudinal
from sim.tire_params import TireParams, TirFileError, default_tire, format_tir, load_tir, parse_tir

TIRE = default_tire()
FZ0 = TIRE.fnomin
KAPPA = np.linspace(-1.0, 1.0, 40001)
ALPHA = np.linspace(-0.6, 0.6, 40001)


def test_shipped_file_holds_the_book_coefficients():
    assert TIRE.fnomin == 4000.0 and TIRE.unloaded_radius == 0.313 and TIRE.longvl == 16.67
    assert (TIRE.pdx1, TIRE.pkx1, TIRE.rbx2) == (1.210, 21.51, -10.77)
    assert (TIRE.pdy1, TIRE.pky1, TIRE.rvy6) == (-0.990, -14.95, -10.71)
    assert TIRE.pdx3 == 0.0 and TIRE.lmux == 1.0


def test_longitudinal_peak_is_pdx1_times_load():
    fx = pure_longitudinal(KAPPA, FZ0, TIRE)
    assert np.max(np.abs(fx)) == pytest.approx(TIRE.pdx1 * FZ0, rel=0.01)


def test_lateral_peak_is_abs_pdy1_times_load():
    # The vertical shift S_Vy moves both peaks by the same amount; their half-sum is D_y.
    fy = pure_lateral(ALPHA, FZ0, TIRE)
    half_peak_to_peak = (fy.max() - fy.min()) / 2
    assert half_peak_to_peak == pytest.approx(abs(TIRE.pdy1) * FZ0, rel=0.01)


@pytest.mark.parametrize("fz", [2000.0, 4000.0, 6000.0])
def test_cornering_stiffness_is_ky_of_4e25(fz):
    dfz = (fz - FZ0) / FZ0
    # Slope at the zero of alpha_y = tan(alpha_iso) + S_Hy, i.e. paper alpha = S_Hy.
    alpha_zero = np.arctan(TIRE.phy1 + TIRE.phy2 * dfz)
    h = 1e-6
    slope = (pure_lateral(alpha_zero + h, fz, TIRE) - pure_lateral(alpha_zero - h, fz, TIRE)) / (
        2 * h
    )
    ky_book = abs(TIRE.pky1) * FZ0 * np.sin(2 * np.arctan(fz / (TIRE.pky2 * FZ0)))
    assert slope == pytest.approx(ky_book, rel=1e-3)
    assert cornering_stiffness(fz, TIRE) == pytest.approx(ky_book, rel=1e-9)


def test_small_positive_alpha_pushes_toward_left():
    assert pure_lateral(0.02, FZ0, TIRE) > 0
    assert combined_forces(0.0, 0.02, FZ0, TIRE)[1] > 0
    assert pure_lateral(-0.02, FZ0, TIRE) < 0


def test_driving_slip_gives_forward_force():
    assert pure_longitudinal(0.05, FZ0, TIRE) > 0 > pure_longitudinal(-0.05, FZ0, TIRE)


@given(
    kappa=st.floats(-1.0, 1.0),
    alpha=st.floats(-0.6, 0.6),
    fz=st.floats(500.0, 8000.0),
)
def test_combined_slip_never_exceeds_pure_slip_peak(kappa, alpha, fz):
    fx, fy = combined_forces(kappa, alpha, fz, TIRE)
    fx_peak = np.max(np.abs(pure_longitudinal(KAPPA, fz, TIRE)))
    fy_peak = np.max(np.abs(pure_lateral(ALPHA, fz, TIRE)))
    assert abs(fx) <= fx_peak * 1.001
    assert abs(fy) <= fy_peak * 1.001


def test_combined_slip_reduces_each_force():
    fx_pure = pure_longitudinal(0.1, FZ0, TIRE)
    fy_pure = pure_lateral(0.1, FZ0, TIRE)
    fx, fy = combined_forces(0.1, 0.1, FZ0, TIRE)
    assert 0 < fx < fx_pure
    assert 0 < fy < fy_pure


def test_half_friction_halves_the_peaks():
    fx1 = np.max(np.abs(pure_longitudinal(KAPPA, FZ0, TIRE)))
    fx05 = np.max(np.abs(pure_longitudinal(KAPPA, FZ0, TIRE, mu=0.5)))
    fy1 = pure_lateral(ALPHA, FZ0, TIRE)
    fy05 = pure_lateral(ALPHA, FZ0, TIRE, mu=0.5)
    assert fx05 == pytest.approx(fx1 / 2, rel=1e-3)
    assert (fy05.max() - fy05.min()) == pytest.approx((fy1.max() - fy1.min()) / 2, rel=1e-3)


def test_zero_load_gives_zero_force():
    fx, fy = combined_forces(0.1, 0.1, 0.0, TIRE)
    assert fx == pytest.approx(0.0, abs=1e-6) and fy == pytest.approx(0.0, abs=1e-6)


def test_vectorized_matches_scalar():
    k = np.array([-0.2, 0.0, 0.05, 0.3])
    a = np.array([0.1, -0.05, 0.0, 0.2])
    fz = np.array([3000.0, 4000.0, 5000.0, 2500.0])
    fx, fy = combined_forces(k, a, fz, TIRE)
    for i in range(4):
        fxi, fyi = combined_forces(k[i], a[i], fz[i], TIRE)
        assert fx[i] == pytest.approx(fxi) and fy[i] == pytest.approx(fyi)


def test_tir_round_trip(tmp_path):
    path = tmp_path / "tire.tir"
    path.write_text(format_tir(TIRE, comment="round trip"))
    back = load_tir(path)
    assert back == TIRE
    fields = [f.name for f in dataclasses.fields(TireParams) if f.name != "unused"]
    assert all(getattr(back, n) == getattr(TIRE, n) for n in fields)


def test_missing_coefficients_are_zero_and_scalings_one():
    params = parse_tir("[VERTICAL]\nFNOMIN = 3000\n[LONGITUDINAL_COEFFICIENTS]\nPDX1 = 1.1 $ mu\n")
    assert params.fnomin == 3000 and params.pdx1 == 1.1
    assert params.pcx1 == 0.0 and params.lmuy == 1.0


def test_comments_and_quoted_strings():
    text = "[MODEL]\nTYRESIDE = 'LEFT $ not a comment'  ! a comment\n! whole line\nPCX1 = 1.5 $ c\n"
    params = parse_tir(text)
    assert params.unused["tyreside"] == "LEFT $ not a comment"
    assert params.pcx1 == 1.5


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("[PARAMETERS]\nPDX1 1.2\n", "line 2: expected 'KEY = value'"),
        ("[PARAMETERS]\nPDX1 = abc\n", "line 2: key PDX1: expected a number"),
        ("PDX1 = 1.0\nPDX1 = 1.1\n", "line 2: key PDX1 given twice"),
        ("[PARAMETERS\n", "line 1: malformed section header"),
        ("NAME = 'open\n", "line 1: key NAME: unterminated quoted string"),
        ("FNOMIN = -3\n", "key FNOMIN must be > 0"),
    ],
)
def test_malformed_file_names_file_line_and_key(text, fragment):
    with pytest.raises(TirFileError, match=r"bad\.tir") as info:
        parse_tir(text, source="bad.tir")
    assert fragment in str(info.value)


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(TirFileError, match="cannot read tire file"):
        load_tir(tmp_path / "nope.tir")
