"""The local frame the reactive planner works in: origin and x axis at the path's point s0.

CommonRoad's curvilinear coordinate system accepts a reference whose unwrapped orientations stay
within [-2 pi, 2 pi] (``commonroad_clcs.clcs.CurvilinearCoordinateSystem.check_ref_path_validity``):
a piece of a lap that starts near heading pi and turns left through a hairpin leaves that range.
In a frame whose x axis is the path's tangent at s0 every piece starts at orientation 0, so a
piece may turn by up to 2 pi either way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LocalFrame:
    """A frame with its origin at ``origin`` (ground frame, m) and its x axis at ``heading``."""

    origin: tuple[float, float]  # m, ground frame
    heading: float  # rad, ground-frame direction of the local x axis

    def _rotation(self) -> np.ndarray:
        c, s = np.cos(self.heading), np.sin(self.heading)
        return np.array([[c, -s], [s, c]])  # local -> ground

    def to_local(self, xy) -> np.ndarray:
        """Ground-frame points (..., 2) m in this frame, (..., 2) m."""
        return (np.asarray(xy, dtype=float) - np.asarray(self.origin)) @ self._rotation()

    def to_ground(self, xy) -> np.ndarray:
        """Points of this frame (..., 2) m in the ground frame, (..., 2) m."""
        return np.asarray(xy, dtype=float) @ self._rotation().T + np.asarray(self.origin)

    def heading_to_local(self, heading):
        """Ground-frame headings (rad) as headings in this frame (rad, not wrapped)."""
        return np.asarray(heading, dtype=float) - self.heading

    def heading_to_ground(self, heading):
        """Headings of this frame (rad) as ground-frame headings (rad, not wrapped)."""
        return np.asarray(heading, dtype=float) + self.heading
