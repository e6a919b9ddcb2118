"""The g-g-v diagram: the quasi-steady accelerations the plant can hold, over speed.

At each speed V of a grid, the boundary is a star around the origin of the path-frame plane
(a_t, a_n) (tangential dV/dt and normal V^2 kappa, m/s^2; positive a_n turns left): its
distance from the origin ``radii[i, j]`` along each direction ``directions[j]`` (rad, 0 =
pure acceleration, pi/2 = pure left turn). Between grid speeds the radii are interpolated
linearly; below the grid the lowest speed's boundary holds, and the diagram knows nothing
above its highest speed (:attr:`GGVDiagram.top_speed`). :mod:`limit.compute` computes it;
``data/`` ships the default car's (:func:`shipped_ggv`).

A :class:`GGVDiagram` is a :class:`nearlimit.qss.AccelerationLimits`: the QSS passes run on
it (:mod:`limit.lap`).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from nearlimit.data_files import read_json, write_atomically

SHIPPED_GGV_FILE = "ggv_bmw320i_mu1.json"
_SPEED_STEP = 0.05  # m/s, grid on which the steady speed limit of a curvature is searched


class GGVError(ValueError):
    """A g-g-v file or value that cannot be used."""


@dataclass(frozen=True)
class GGVDiagram:
    """Boundary radii (m/s^2) over speeds (m/s) and directions (rad) (module docstring)."""

    speeds: tuple[float, ...]  # m/s, increasing, (m,)
    directions: tuple[float, ...]  # rad, increasing in [-pi, pi), (k,)
    radii: tuple[tuple[float, ...], ...]  # m/s^2, (m, k): the boundary's distance from the origin
    mu: float = 1.0  # road friction
    metadata: dict = field(default_factory=dict, compare=False)  # car, solver, how computed

    def __post_init__(self):
        speeds, directions = np.asarray(self.speeds), np.asarray(self.directions)
        if speeds.ndim != 1 or len(speeds) < 1 or np.any(np.diff(speeds) <= 0) or speeds[0] <= 0:
            raise GGVError(f"speeds must be positive and increasing, got {self.speeds}")
        if len(directions) < 3 or np.any(np.diff(directions) <= 0):
            raise GGVError("directions must be at least 3 increasing angles (rad)")
        if np.shape(self.radii) != (len(speeds), len(directions)):
            raise GGVError(
                f"radii must be (speeds, directions) = ({len(speeds)}, {len(directions)}), "
                f"got {np.shape(self.radii)}"
            )
        if not np.all(np.isfinite(self.radii)) or np.min(self.radii) < 0:
            raise GGVError("radii must be finite and >= 0")
        if not self.mu > 0:
            raise GGVError(f"mu must be > 0, got {self.mu}")

    @property
    def top_speed(self) -> float:
        """The highest speed of the grid, m/s: the diagram says nothing above it."""
        return float(self.speeds[-1])

    def radii_at(self, speed: float) -> np.ndarray:
        """Boundary radii (k,) m/s^2 at ``speed`` (m/s), interpolated in speed."""
        radii, speeds = np.asarray(self.radii), np.asarray(self.speeds)
        if len(speeds) == 1:
            return radii[0].copy()
        v = float(np.clip(speed, speeds[0], speeds[-1]))
        i = int(np.clip(np.searchsorted(speeds, v, side="right") - 1, 0, len(speeds) - 2))
        weight = (v - speeds[i]) / (speeds[i + 1] - speeds[i])
        return (1.0 - weight) * radii[i] + weight * radii[i + 1]

    def boundary(self, speed: float) -> np.ndarray:
        """The boundary's vertices (k, 2) [a_t, a_n] in m/s^2 at ``speed`` (m/s)."""
        r = self.radii_at(speed)
        angles = np.asarray(self.directions)
        return np.column_stack([r * np.cos(angles), r * np.sin(angles)])

    def radius_along(self, speed: float, directions: np.ndarray) -> np.ndarray:
        """The boundary's distance from the origin (m/s^2) along each of ``directions`` (n,)
        rad at ``speed`` (m/s): where each ray crosses the edge between the two vertices
        about it (the boundary is the polygon of :meth:`boundary`)."""
        vertices = self.boundary(speed)
        grid = np.asarray(self.directions)
        angles = np.mod(np.asarray(directions, dtype=float) - grid[0], 2 * np.pi) + grid[0]
        start = np.searchsorted(grid, angles, side="right") - 1
        a, b = vertices[start], vertices[(start + 1) % len(grid)]
        edge = b - a
        ray = np.column_stack([np.cos(angles), np.sin(angles)])
        along = ray[:, 0] * edge[:, 1] - ray[:, 1] * edge[:, 0]
        return (a[:, 0] * edge[:, 1] - a[:, 1] * edge[:, 0]) / along

    def max_normal(self, speed: float, side: float = 1.0) -> float:
        """Largest |a_n| (m/s^2) at ``speed`` turning left (side > 0) or right, at any a_t."""
        normal = self.boundary(speed)[:, 1] * np.sign(side)
        return float(max(normal.max(), 0.0))

    def tangential_limits(self, speed: float, normal: float) -> tuple[float, float]:
        """(a_t min <= 0, a_t max), m/s^2: the outermost crossings of the line a_n = ``normal``
        with the boundary at ``speed``. Beyond the largest |a_n| the limits of the boundary's
        tip on that side."""
        vertices = self.boundary(speed)
        side = 1.0 if normal >= 0 else -1.0
        tip = self.max_normal(speed, side)
        level = side * min(abs(normal), tip * (1.0 - 1e-9))
        closed = np.vstack([vertices, vertices[:1]])
        a, b = closed[:-1], closed[1:]
        crossing = (a[:, 1] - level) * (b[:, 1] - level) <= 0
        crossing &= a[:, 1] != b[:, 1]
        share = (level - a[crossing, 1]) / (b[crossing, 1] - a[crossing, 1])
        tangential = a[crossing, 0] + share * (b[crossing, 0] - a[crossing, 0])
        if tangential.size == 0:  # only at the tip of a degenerate boundary
            return 0.0, 0.0
        return float(min(tangential.min(), 0.0)), float(tangential.max())

    def steady_normal(self, speed: float, side: float = 1.0) -> float:
        """|a_n| (m/s^2) of the boundary at a_t = 0 on one side: what a circle at constant
        ``speed`` holds."""
        vertices = self.boundary(speed)
        closed = np.vstack([vertices, vertices[:1]])
        a, b = closed[:-1], closed[1:]
        crossing = (a[:, 0] * b[:, 0] <= 0) & (a[:, 0] != b[:, 0])
        share = -a[crossing, 0] / (b[crossing, 0] - a[crossing, 0])
        normal = (a[crossing, 1] + share * (b[crossing, 1] - a[crossing, 1])) * np.sign(side)
        return float(max(normal.max(), 0.0))

    def speed_limit(self, curvature: np.ndarray) -> np.ndarray:
        """Largest speed (n,) m/s at which v^2 |kappa| <= the largest |a_n| at v, for the
        curvatures (n,) 1/m (signed: the side matters), capped at :attr:`top_speed`."""
        curvature = np.asarray(curvature, dtype=float)
        grid = np.arange(_SPEED_STEP, self.top_speed + _SPEED_STEP / 2, _SPEED_STEP)
        limits = np.empty_like(curvature)
        for side in (1.0, -1.0):
            capacity = np.array([self.max_normal(v, side) for v in grid])
            mask = curvature >= 0 if side > 0 else curvature < 0
            need = grid[None, :] ** 2 * np.abs(curvature[mask])[:, None]
            # The first grid speed that needs more than the car has; the one below it holds.
            over = need > capacity[None, :]
            first = np.where(over.any(axis=1), over.argmax(axis=1), len(grid))
            limits[mask] = np.where(first > 0, grid[np.maximum(first - 1, 0)], 0.0)
        return np.where(np.abs(curvature) < 1e-12, self.top_speed, limits)

    def fingerprint(self) -> str:
        """A short hash of the diagram's content (speeds, directions, radii, mu)."""
        text = json.dumps([self.speeds, self.directions, self.radii, self.mu])
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def to_dict(self) -> dict[str, Any]:
        """The g-g-v file's content (docs/design.md "g-g-v file")."""
        return {
            "speeds": list(self.speeds),
            "directions": list(self.directions),
            "radii": [list(row) for row in self.radii],
            "mu": self.mu,
            "metadata": dict(self.metadata),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<dict>") -> GGVDiagram:
        """Read the g-g-v file's content; raises :class:`GGVError` naming the field."""
        missing = [k for k in ("speeds", "directions", "radii", "mu") if k not in data]
        if missing:
            raise GGVError(f"{source}: missing fields {missing}")
        try:
            return cls(
                speeds=tuple(float(v) for v in data["speeds"]),
                directions=tuple(float(v) for v in data["directions"]),
                radii=tuple(tuple(float(r) for r in row) for row in data["radii"]),
                mu=float(data["mu"]),
                metadata=dict(data.get("metadata", {})),
            )
        except (TypeError, ValueError) as err:
            raise GGVError(f"{source}: {err}") from None

    def save(self, path: str | Path) -> None:
        """Write the g-g-v file (JSON), atomically."""
        write_atomically(path, json.dumps(self.to_dict(), indent=1) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> GGVDiagram:
        """Read a g-g-v file (JSON)."""
        return cls.from_dict(read_json(path, "g-g-v file", GGVError), source=str(path))


def shipped_ggv() -> GGVDiagram:
    """The default car's g-g-v diagram at mu = 1 (BMW 320i plant), shipped in limit/data."""
    resource = resources.files("limit") / "data" / SHIPPED_GGV_FILE
    return GGVDiagram.from_dict(json.loads(resource.read_text()), source=str(resource))
