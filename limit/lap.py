"""The limit lap: the minimum time along a path on the car's g-g-v diagram.

The QSS passes of :func:`nearlimit.qss.limits_profile` run on the g-g-v diagram
(:mod:`limit.ggv`) under the quasi-steady assumption stated there: at every point of the path
the car holds a quasi-steady state of the plant at its speed, v^2 kappa and dV/dt, the
transients between states (yaw, roll, pitch, wheel spin) are ignored, and the car follows
the path exactly. The diagram's top speed caps the speed (``top_speed_reached`` says when the
cap is what limits the lap).

Results are cached per scenario content: a hash of what the lap depends on (the path's
samples, mu, the start speed and the diagram's fingerprint) names a JSON file in
:func:`nearlimit.data_files.cache_directory`; a changed path, friction or diagram is a new entry.
"""

from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import dataclass

import numpy as np

from limit.ggv import GGVDiagram, shipped_ggv
from nearlimit.data_files import cache_directory, write_atomically
from nearlimit.path import ReferencePath
from nearlimit.qss import SpeedProfile, limits_profile

logger = logging.getLogger(__name__)

LAP_SPACING = 0.5  # m, the passes' sample spacing (as the QSS lap's)
_CACHE_VERSION = 1  # bump when the lap's computation changes


@dataclass(frozen=True)
class LimitLap:
    """The limit lap of a path (module docstring)."""

    profile: SpeedProfile  # the speed along the path
    mu: float  # road friction
    start_speed: float  # m/s
    ggv_fingerprint: str  # limit.ggv.GGVDiagram.fingerprint of the diagram it ran on
    top_speed_reached: bool  # the diagram's top speed capped the profile somewhere

    @property
    def lap_time(self) -> float:
        """s."""
        return self.profile.lap_time


def ggv_for(mu: float) -> GGVDiagram:
    """The default car's diagram at road friction ``mu``: the shipped one at its mu, else
    computed from the plant (about a minute) and cached."""
    shipped = shipped_ggv()
    if np.isclose(mu, shipped.mu):
        return shipped
    from limit.compute import compute_ggv

    path = cache_directory() / f"ggv_mu{mu:.4f}.json"
    if path.is_file():
        return GGVDiagram.load(path)
    logger.info("computing the g-g-v diagram at mu = %s (cached in %s)", mu, path)
    diagram = compute_ggv(mu=mu)
    path.parent.mkdir(parents=True, exist_ok=True)
    diagram.save(path)
    return diagram


def lap_key(path: ReferencePath, mu: float, start_speed: float, ggv: GGVDiagram) -> str:
    """The cache key: a hash of the path's samples, mu, the start speed and the diagram."""
    s = np.linspace(0.0, path.length, max(int(path.length / LAP_SPACING), 2) + 1)
    digest = hashlib.sha256()
    digest.update(np.round(path.position(s), 9).tobytes())
    digest.update(np.round(path.curvature_at(s), 12).tobytes())
    digest.update(json.dumps([mu, start_speed, ggv.fingerprint(), _CACHE_VERSION]).encode())
    return digest.hexdigest()[:24]


def limit_lap(
    path: ReferencePath,
    mu: float,
    start_speed: float,
    ggv: GGVDiagram | None = None,
    cache: bool = True,
) -> LimitLap:
    """The limit lap of ``path`` at road friction ``mu`` from ``start_speed`` (m/s) on
    ``ggv`` (default :func:`ggv_for` ``mu``), from the cache when it holds it."""
    ggv = ggv or ggv_for(mu)
    file = cache_directory() / "limit_laps" / f"{lap_key(path, mu, start_speed, ggv)}.json"
    if cache and file.is_file():
        data = json.loads(file.read_text())
        profile = SpeedProfile(
            np.array(data["s"]), np.array(data["speed"]), np.array(data["accel"]), data["lap_time"]
        )
        return LimitLap(profile, mu, start_speed, ggv.fingerprint(), data["top_speed_reached"])
    profile = limits_profile(path, ggv, start_speed, LAP_SPACING)
    capped = bool(np.any(profile.speed >= ggv.top_speed - 1e-9))
    lap = LimitLap(profile, mu, start_speed, ggv.fingerprint(), capped)
    if cache:
        file.parent.mkdir(parents=True, exist_ok=True)
        data = {
            "lap_time": profile.lap_time,
            "s": profile.s.tolist(),
            "speed": profile.speed.tolist(),
            "accel": profile.accel.tolist(),
            "top_speed_reached": capped,
        }
        write_atomically(file, json.dumps(data))
    return lap
