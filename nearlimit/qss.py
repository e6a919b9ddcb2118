"""The quasi-steady-state (QSS) speed profile: the physical limit runs are compared with.

Along the reference path, the speed is bounded by the lateral limit v^2 |kappa| <= beta
(the envelope's lateral semi-axis at the road's mu); a forward pass accelerates with what
the friction ellipse leaves at that lateral acceleration, capped by a_max(v); a backward
pass brakes the same way with a_min(v). The lap time integrates ds / v.
"""

from __future__ import annotations

from dataclasses import dataclass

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


def limited_speeds(
    s: np.ndarray,
    lateral_limit: np.ndarray,
    envelope: AccelerationEnvelope,
    start_speed: float,
    braking_share: float = 1.0,
) -> np.ndarray:
    """The forward and backward passes of the module docstring on samples ``s`` (n,) m with
    the lateral speed limit ``lateral_limit`` (n,) m/s = sqrt(beta / |kappa|): the speeds (n,),
    m/s. Braking uses ``braking_share`` of a_min(v)."""
    ds = np.diff(s)

    def available(v, limit, bound, share):
        lateral = np.minimum((v / limit) ** 2, 1.0)
        ellipse = envelope.alpha * np.sqrt(1.0 - lateral**2)
        return share * min(ellipse, abs(float(bound(v))))

    v = np.array(lateral_limit, dtype=float)
    v[0] = min(v[0], start_speed)
    for i in range(len(s) - 1):
        a = available(v[i], lateral_limit[i], envelope.a_max, 1.0)
        v[i + 1] = min(v[i + 1], np.sqrt(v[i] ** 2 + 2 * a * ds[i]))
    for i in range(len(s) - 2, -1, -1):
        a = available(v[i + 1], lateral_limit[i + 1], envelope.a_min, braking_share)
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2 * a * ds[i]))
    return v


def qss_profile(
    path: ReferencePath,
    envelope: AccelerationEnvelope,
    start_speed: float,
    spacing: float = 0.5,
    v_cap: float = 80.0,
) -> SpeedProfile:
    """QSS profile (module docstring); ``envelope`` already scaled to the road's mu."""
    s = np.linspace(0.0, path.length, max(int(path.length / spacing), 2) + 1)
    kappa = np.abs(path.curvature_at(s))
    lateral_limit = np.minimum(np.sqrt(envelope.beta / np.maximum(kappa, 1e-9)), v_cap)
    v = limited_speeds(s, lateral_limit, envelope, start_speed)
    mean = np.maximum((v[1:] + v[:-1]) / 2, 1e-3)
    lap = float(np.sum(np.diff(s) / mean))
    accel = np.gradient(v**2 / 2, s)
    return SpeedProfile(s, v, accel, lap)
