"""Numerics every floor may use: fixed-step integrators and the CasADi/numpy bridge.

Holds: ``integrate`` (explicit Euler, RK4 of any ``f(x, u, *params)``), ``symbolic``
(CasADi's numpy mode as a scoped switch, ``vertcat`` for numpy and symbols alike),
``constants`` (physical constants, one definition each).

May import: numpy, casadi (nothing of this project).
"""
