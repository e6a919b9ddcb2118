"""Low-level controllers by name, with the one default every entry point uses."""

from __future__ import annotations

from controllers.paper_pid import PaperController
from controllers.speed_loop import LowLevelController, SpeedLoopGains
from controllers.stanley import StanleyController
from sim.vehicle import VehicleParams

CONTROLLERS: dict[str, type[LowLevelController]] = {
    "stanley": StanleyController,  # the default: geometric tracking at the CoG
    "paper": PaperController,  # the paper's look-ahead lateral PID
}
DEFAULT_CONTROLLER = "stanley"


class UnknownControllerError(ValueError):
    """A controller name that is not in :data:`CONTROLLERS`."""


def make_controller(
    name: str,
    vehicle: VehicleParams,
    mu: float,
    period: float,
    friction_cap: bool = True,
    driven_axle_cap: bool = True,
) -> LowLevelController:
    """A low-level controller by name (:data:`CONTROLLERS`); ``friction_cap`` and
    ``driven_axle_cap`` as :class:`controllers.speed_loop.SpeedLoopGains`."""
    if name not in CONTROLLERS:
        raise UnknownControllerError(
            f"unknown controller {name!r}; available: {', '.join(CONTROLLERS)}"
        )
    speed = SpeedLoopGains(friction_cap=friction_cap, driven_axle_cap=driven_axle_cap)
    return CONTROLLERS[name](vehicle, mu=mu, period=period, speed=speed)
