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


def qss_profile(
    path: ReferencePath,
    envelope: AccelerationEnvelope,
    start_speed: float,
    spacing: float = 0.5,
    v_cap: float = 80.0,
) -> SpeedProfile:
    """QSS profile (module docstring); ``envelope`` already scaled to the road's mu."""
    s = np.linspace(0.0, path.length, max(int(path.length / spacing), 2) + 1)
    ds = np.diff(s)
    kappa = np.abs(path.curvature_at(s))
    lateral_limit = np.minimum(np.sqrt(envelope.beta / np.maximum(kappa, 1e-9)), v_cap)

    def available(v, k, bound):
        lateral = np.minimum(v * v * k / envelope.beta, 1.0)
        ellipse = envelope.alpha * np.sqrt(1.0 - lateral**2)
        return min(ellipse, abs(float(bound(v))))

    v = lateral_limit.copy()
    v[0] = min(v[0], start_speed)
    for i in range(len(s) - 1):
        a = available(v[i], kappa[i], envelope.a_max)
        v[i + 1] = min(v[i + 1], np.sqrt(v[i] ** 2 + 2 * a * ds[i]))
    for i in range(len(s) - 2, -1, -1):
        a = available(v[i + 1], kappa[i + 1], envelope.a_min)
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2 * a * ds[i]))
    mean = np.maximum((v[1:] + v[:-1]) / 2, 1e-3)
    lap = float(np.sum(ds / mean))
    accel = np.gradient(v**2 / 2, s)
    return SpeedProfile(s, v, accel, lap)
