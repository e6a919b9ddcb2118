"""CasADi symbols through numpy functions, so one model definition serves numpy and CasADi.

The models (tire, plant, double integrator, bicycle) are written with numpy operations.
CasADi >= 3.7 evaluates numpy ufuncs on its symbols in a type-preserving way once its
numpy mode is switched on; every module that builds CasADi functions from those models
calls :func:`enable_casadi_numpy` first.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def enable_casadi_numpy() -> None:
    """Switch CasADi to its casadi-aware numpy mode (idempotent; older CasADi keeps legacy mode)."""
    set_mode = getattr(ca.GlobalOptions, "setNumpyMode", None)
    if set_mode is not None:
        set_mode(1)


def vertcat(*items):
    """Stack scalars or 1-d pieces: ``casadi.vertcat`` for symbols, ``numpy.hstack`` otherwise."""
    if any(isinstance(item, ca.SX | ca.MX) for item in items):
        return ca.vertcat(*items)
    return np.hstack([np.asarray(item, dtype=float).ravel() for item in items])
