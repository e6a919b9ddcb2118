"""Steady-state Magic Formula tire, pure and combined slip (Pacejka 2006, 4.E1-4.E67).

Zero camber, no turn slip, scaling factors from :class:`~sim.tire_params.TireParams`.
Every function is written with numpy operations only, so it evaluates numpy arrays
(vectorized, broadcasting) and CasADi SX/MX symbols alike (CasADi's numpy mode, see
:mod:`numerics.symbolic`): the plant is compiled from these same functions.

Sign conventions (docs/design.md "Tire"): ``kappa`` is the slip ratio, positive when driving; ``alpha``
is the slip angle with the paper's sign, positive alpha pushes the tire toward +y (left).
The coefficient set is in the ISO convention, where a positive ISO slip angle gives a
negative lateral force; the map ``alpha_iso = -alpha`` is made once, in :func:`_iso_alpha`.
Forces are in the wheel frame, x forward, y left, in N.
"""

from __future__ import annotations

import numpy as np

from sim.tire_params import TireParams

_EPS = 1e-6  # avoids 0/0 in B = K / (C D) at zero load (Pacejka 2006, epsilon_x, epsilon_y)


def _iso_alpha(alpha):
    """ISO slip angle from the paper's slip angle (the only place the sign flips)."""
    return -alpha


def _normalized_load_change(fz, p: TireParams):
    """dfz of 4.E2a: (Fz - Fz0') / Fz0' with Fz0' = LFZO * FNOMIN."""
    fz0 = p.lfzo * p.fnomin
    return (fz - fz0) / fz0


def _magic_formula(x, b, c, d, e):
    """y = D sin(C arctan(B x - E (B x - arctan(B x)))), Pacejka 2006 4.E6."""
    bx = b * x
    return d * np.sin(c * np.arctan(bx - e * (bx - np.arctan(bx))))


def _weighting(x, b, c, e):
    """cos(C arctan(B x - E (B x - arctan(B x)))), the shape of the combined-slip weights."""
    bx = b * x
    return np.cos(c * np.arctan(bx - e * (bx - np.arctan(bx))))


def _pure_longitudinal_iso(kappa, fz, p: TireParams, mu):
    """Fx0 of 4.E9-4.E18 (ISO), returns (fx0, mu_x)."""
    dfz = _normalized_load_change(fz, p)
    lmux = p.lmux * mu
    shx = (p.phx1 + p.phx2 * dfz) * p.lhx
    kx = kappa + shx
    cx = p.pcx1 * p.lcx
    mux = (p.pdx1 + p.pdx2 * dfz) * lmux
    dx = mux * fz
    ex = np.minimum(
        (p.pex1 + p.pex2 * dfz + p.pex3 * dfz**2) * (1.0 - p.pex4 * np.sign(kx)) * p.lex, 1.0
    )
    kxk = fz * (p.pkx1 + p.pkx2 * dfz) * np.exp(p.pkx3 * dfz) * p.lkx
    bx = kxk / (cx * dx + _EPS)
    svx = fz * (p.pvx1 + p.pvx2 * dfz) * p.lvx * lmux
    return _magic_formula(kx, bx, cx, dx, ex) + svx, mux


def cornering_stiffness(fz, p: TireParams):
    """|K_y alpha| of 4.E25 at zero camber, N/rad (positive with the paper's sign)."""
    fz0 = p.lfzo * p.fnomin
    return np.abs(p.pky1 * fz0 * np.sin(p.pky4 * np.arctan(fz / (p.pky2 * fz0))) * p.lky)


def _pure_lateral_iso(alpha_iso, fz, p: TireParams, mu):
    """Fy0 of 4.E19-4.E30 (ISO, zero camber), returns (fy0, mu_y)."""
    dfz = _normalized_load_change(fz, p)
    fz0 = p.lfzo * p.fnomin
    lmuy = p.lmuy * mu
    alpha_star = np.tan(alpha_iso)
    shy = (p.phy1 + p.phy2 * dfz) * p.lhy
    ay = alpha_star + shy
    cy = p.pcy1 * p.lcy
    muy = (p.pdy1 + p.pdy2 * dfz) * lmuy
    dy = muy * fz
    ey = np.minimum((p.pey1 + p.pey2 * dfz) * (1.0 - p.pey3 * np.sign(ay)) * p.ley, 1.0)
    kya = p.pky1 * fz0 * np.sin(p.pky4 * np.arctan(fz / (p.pky2 * fz0))) * p.lky
    by = kya / (cy * dy + _EPS)
    svy = fz * (p.pvy1 + p.pvy2 * dfz) * p.lvy * lmuy
    return _magic_formula(ay, by, cy, dy, ey) + svy, muy


def pure_longitudinal(kappa, fz, params: TireParams, mu=1.0):
    """Longitudinal force at pure slip, N. kappa: slip ratio (-), fz: normal load (N), any
    broadcastable shapes; mu scales the peak (LMUX). Pacejka 2006 4.E9."""
    return _pure_longitudinal_iso(kappa, fz, params, mu)[0]


def pure_lateral(alpha, fz, params: TireParams, mu=1.0):
    """Lateral force at pure slip, N, positive toward +y for positive alpha (rad, paper's sign).
    mu scales the peak (LMUY). Pacejka 2006 4.E19."""
    return _pure_lateral_iso(_iso_alpha(alpha), fz, params, mu)[0]


def combined_forces(kappa, alpha, fz, params: TireParams, mu=1.0):
    """(fx, fy) at combined slip, N, in the wheel frame (Pacejka 2006 4.E50-4.E67).

    kappa: slip ratio (-), alpha: slip angle (rad, paper's sign), fz: normal load (N), all
    broadcastable; mu: road friction scaling the peaks (LMUX, LMUY).
    """
    p = params
    alpha_iso = _iso_alpha(alpha)
    dfz = _normalized_load_change(fz, p)
    fx0, _ = _pure_longitudinal_iso(kappa, fz, p, mu)
    fy0, muy = _pure_lateral_iso(alpha_iso, fz, p, mu)
    alpha_star = np.tan(alpha_iso)

    # Longitudinal force reduced by slip angle, 4.E50-4.E57.
    shxa = p.rhx1
    bxa = p.rbx1 * np.cos(np.arctan(p.rbx2 * kappa)) * p.lxal
    cxa = p.rcx1
    exa = np.minimum(p.rex1 + p.rex2 * dfz, 1.0)
    gxa = _weighting(alpha_star + shxa, bxa, cxa, exa) / _weighting(shxa, bxa, cxa, exa)
    fx = gxa * fx0

    # Lateral force reduced by slip ratio plus the kappa-induced ply-steer force, 4.E58-4.E67.
    shyk = p.rhy1 + p.rhy2 * dfz
    byk = p.rby1 * np.cos(np.arctan(p.rby2 * (alpha_star - p.rby3))) * p.lyka
    cyk = p.rcy1
    eyk = np.minimum(p.rey1 + p.rey2 * dfz, 1.0)
    gyk = _weighting(kappa + shyk, byk, cyk, eyk) / _weighting(shyk, byk, cyk, eyk)
    dvyk = muy * fz * (p.rvy1 + p.rvy2 * dfz) * np.cos(np.arctan(p.rvy4 * alpha_star))
    svyk = dvyk * np.sin(p.rvy5 * np.arctan(p.rvy6 * kappa)) * p.lvyka
    fy_iso = gyk * fy0 + svyk
    return fx, fy_iso
