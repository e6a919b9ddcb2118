"""What the planners know of the car: its geometry and steering limit.

The planning core does not import the simulated car (:mod:`sim`); the layer that knows both
(``experiments``, the tests) builds a :class:`CarGeometry` from
:class:`sim.vehicle.VehicleParams` and hands it to the planners and the obstacle margins. The
defaults are the same BMW 320i (CommonRoad vehicle 2) as ``VehicleParams``' defaults, for
planners used on their own; ``tests/test_layering.py`` checks that the two agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CarGeometry:
    """The car as a planner sees it (BMW 320i, CommonRoad vehicle 2, by default)."""

    cg_to_front: float = 1.156  # m, l_f: centre of gravity to the front axle
    cg_to_rear: float = 1.423  # m, l_r: centre of gravity to the rear axle
    half_length: float = 2.254  # m, centre of gravity to the farther bumper (4.508 / 2)
    half_width: float = 0.805  # m, half the body's width (1.61 / 2)
    max_steer: float = 0.6  # rad, front steering limit

    def __post_init__(self):
        for name in ("cg_to_front", "cg_to_rear", "half_length", "half_width", "max_steer"):
            value = getattr(self, name)
            if not value > 0:
                raise ValueError(f"car geometry: {name} must be > 0, got {value}")

    @property
    def wheelbase(self) -> float:
        """m, l_f + l_r."""
        return self.cg_to_front + self.cg_to_rear

    @property
    def max_curvature(self) -> float:
        """1/m, the tightest path the steering limit allows: tan(max_steer) / wheelbase
        (kinematic bicycle, rear-axle reference)."""
        return float(np.tan(self.max_steer) / self.wheelbase)
