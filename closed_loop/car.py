"""The planners' view of the simulated car, built from the plant's own parameters."""

from __future__ import annotations

from nearlimit.car import CarGeometry
from nearlimit.obstacles import ParabolaMargins
from sim.vehicle import VehicleParams


def car_geometry(vehicle: VehicleParams) -> CarGeometry:
    """The :class:`CarGeometry` of ``vehicle`` (footprint centred on the centre of gravity)."""
    return CarGeometry(
        cg_to_front=vehicle.cg_to_front,
        cg_to_rear=vehicle.cg_to_rear,
        half_length=vehicle.length / 2,
        half_width=vehicle.width / 2,
        max_steer=vehicle.max_steer,
    )


def parabola_margins(vehicle: VehicleParams) -> ParabolaMargins:
    """Obstacle parabola margins (the other fields at their defaults) for ``vehicle``'s footprint."""
    car = car_geometry(vehicle)
    return ParabolaMargins(half_length=car.half_length, half_width=car.half_width)
