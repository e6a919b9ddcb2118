"""CasADi symbols through numpy functions, so one model definition serves numpy and CasADi.

The models (tire, plant, double integrator, bicycle) are written with numpy operations.
CasADi >= 3.7 evaluates numpy ufuncs on its symbols in a type-preserving way in its numpy
mode, a process-wide CasADi option. :func:`casadi_numpy` switches it on only while a module
builds CasADi functions from those models, and puts the caller's mode back afterwards, so
importing this project changes nothing in a user's own CasADi code.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import casadi as ca
import numpy as np

_NUMPY_MODE = 1  # CasADi's casadi-aware numpy mode


@contextlib.contextmanager
def casadi_numpy() -> Iterator[None]:
    """Inside the block, numpy functions on CasADi symbols return CasADi symbols (CasADi's
    numpy mode 1); the previous mode is restored on exit. Older CasADi has no such switch
    and keeps its legacy behaviour."""
    get_mode = getattr(ca.GlobalOptions, "getNumpyMode", None)
    set_mode = getattr(ca.GlobalOptions, "setNumpyMode", None)
    if get_mode is None or set_mode is None:
        yield
        return
    previous = get_mode()
    set_mode(_NUMPY_MODE)
    try:
        yield
    finally:
        set_mode(previous)


def vertcat(*items):
    """Stack scalars or 1-d pieces: ``casadi.vertcat`` for symbols, ``numpy.hstack`` otherwise."""
    if any(isinstance(item, ca.SX | ca.MX) for item in items):
        return ca.vertcat(*items)
    return np.hstack([np.asarray(item, dtype=float).ravel() for item in items])
