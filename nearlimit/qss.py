"""The quasi-steady-state (QSS) speed profile along a path, under a set of accelerations.

Quasi-steady: at every point the car is taken to hold a steady state at its speed, normal
acceleration v^2 kappa and tangential acceleration (its yaw, roll, pitch and wheel dynamics
settled, the transients between them ignored). Along the reference path, the speed is
bounded by the lateral limit of each curvature; a forward pass accelerates with what the
acceleration set leaves at that normal acceleration, a backward pass brakes the same way
(:func:`speed_passes`, for any :class:`AccelerationLimits`). The lap time integrates ds / v.

Under the planners' envelope (:func:`qss_profile`): the lateral limit is v^2 |kappa| <= beta
(the envelope's lateral semi-axis at the road's mu), the forward pass accelerates with what
the friction ellipse and the polygon leave, capped by a_max(v), the backward pass brakes the
same way, capped by a_min(v).
Under the car's own g-g-v diagram (:mod:`limit`): :func:`limits_profile`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from nearlimit.envelope import AccelerationEnvelope
from nearlimit.path import ReferencePath


@dataclass(frozen=True)
class SpeedProfile:
    """Speed along a path: ``s`` (n,) m, ``speed`` (n,) m/s, ``accel`` (n,) m/s^2 (ds/dt-based)."""

    s: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    lap_time: float  # s

    def speed_at(self, s):
        return np.interp(s, self.s, self.speed)

    def accel_at(self, s):
        return np.interp(s, self.s, self.accel)


class AccelerationLimits(Protocol):
    """A speed-dependent set of path-frame accelerations (a_t = dV/dt, a_n = V^2 kappa)."""

    def speed_limit(self, curvature: np.ndarray) -> np.ndarray:
        """Largest steady speed (n,) m/s on each signed curvature (n,) 1/m."""
        ...

    def tangential_limits(self, speed: float, normal: float) -> tuple[float, float]:
        """(a_t min <= 0, a_t max), m/s^2, at ``speed`` (m/s) and normal acceleration
        ``normal`` (m/s^2, signed)."""
        ...


def speed_passes(
    s: np.ndarray,
    speed_limit: np.ndarray,
    accel_available: Callable[[int, float], float],
    brake_available: Callable[[int, float], float],
    start_speed: float,
) -> np.ndarray:
    """The forward and backward passes of the module docstring on samples ``s`` (n,) m under
    the speed limits (n,) m/s: the speeds (n,), m/s. ``accel_available(i, v)`` is the
    tangential acceleration (m/s^2, negative where the car cannot hold its speed) at sample
    i and speed v, ``brake_available(i, v)`` the deceleration (m/s^2, >= 0)."""
    ds = np.diff(s).tolist()  # Python floats: the passes are sequential, numpy scalars slow
    v = np.array(speed_limit, dtype=float).tolist()
    v[0] = min(v[0], start_speed)
    for i in range(len(ds)):
        reach = v[i] ** 2 + 2 * accel_available(i, v[i]) * ds[i]
        v[i + 1] = min(v[i + 1], math.sqrt(max(reach, 0.0)))
    for i in range(len(ds) - 1, -1, -1):
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * brake_available(i + 1, v[i + 1]) * ds[i]))
    return np.array(v)


def limited_speeds(
    s: np.ndarray,
    lateral_limit: np.ndarray,
    envelope: AccelerationEnvelope,
    start_speed: float,
    braking_share: float | np.ndarray = 1.0,
) -> np.ndarray:
    """The forward and backward passes of the module docstring on samples ``s`` (n,) m with
    the lateral speed limit ``lateral_limit`` (n,) m/s = sqrt(beta / |kappa|): the speeds (n,),
    m/s. Braking uses ``braking_share`` (one, or (n,): one per sample) of a_min(v)."""

    limit = np.asarray(lateral_limit, dtype=float).tolist()
    shares = np.broadcast_to(np.asarray(braking_share, dtype=float), np.shape(s)).tolist()

    room_lines = envelope.tangential_room_lines()
    alpha, beta = envelope.alpha, envelope.beta

    def available(i, v, bound, share, side):
        lateral = min((v / limit[i]) ** 2, 1.0)
        room = min(alpha * math.sqrt(1.0 - lateral**2), abs(float(bound(v))))
        for at_zero, slope in room_lines[side]:
            room = min(room, max(at_zero - slope * beta * lateral, 0.0))
        return share * room

    return speed_passes(
        s,
        lateral_limit,
        lambda i, v: available(i, v, envelope.a_max, 1.0, 0),
        lambda i, v: available(i, v, envelope.a_min, shares[i], 1),
        start_speed,
    )


def qss_profile(
    path: ReferencePath,
    envelope: AccelerationEnvelope,
    start_speed: float,
    spacing: float = 0.5,
    v_cap: float = 80.0,
) -> SpeedProfile:
    """QSS profile (module docstring); ``envelope`` already scaled to the road's mu."""
    s = _samples(path, spacing)
    kappa = np.abs(path.curvature_at(s))
    lateral_limit = np.minimum(np.sqrt(envelope.beta / np.maximum(kappa, 1e-9)), v_cap)
    return _profile(s, limited_speeds(s, lateral_limit, envelope, start_speed))


def limits_profile(
    path: ReferencePath, limits: AccelerationLimits, start_speed: float, spacing: float = 0.5
) -> SpeedProfile:
    """QSS profile (module docstring) under a speed-dependent acceleration set ``limits``,
    e.g. the car's g-g-v diagram; its speed limits cap the speed."""
    s = _samples(path, spacing)
    kappa = path.curvature_at(s)

    def accel(i, v):
        return limits.tangential_limits(v, v**2 * kappa[i])[1]

    def brake(i, v):
        return -limits.tangential_limits(v, v**2 * kappa[i])[0]

    return _profile(s, speed_passes(s, limits.speed_limit(kappa), accel, brake, start_speed))


def _samples(path: ReferencePath, spacing: float) -> np.ndarray:
    """Arc lengths (n,) m every ``spacing`` m or less over the path."""
    return np.linspace(0.0, path.length, max(int(path.length / spacing), 2) + 1)


def _profile(s: np.ndarray, v: np.ndarray) -> SpeedProfile:
    """The profile of speeds (n,) m/s at samples (n,) m: accelerations and the lap time."""
    mean = np.maximum((v[1:] + v[:-1]) / 2, 1e-3)
    lap = float(np.sum(np.diff(s) / mean))
    accel = np.gradient(v**2 / 2, s)
    return SpeedProfile(s, v, accel, lap)
