"""Planners and low-level controllers by name, as the command line and the experiments know
them (docs/design.md "Planner interface")."""

from __future__ import annotations

from typing import TYPE_CHECKING

from nearlimit.envelope import AccelerationEnvelope
from nearlimit.horizon import HorizonConfig
from nearlimit.planning import Planner

if TYPE_CHECKING:
    from controllers.speed_loop import LowLevelController
    from sim.vehicle import VehicleParams

AVAILABLE = {
    "nlp": ("double-integrator", "realtime"),
    "nlp-converged": ("double-integrator", "converged"),
    "kinematic": ("kinematic-bicycle", "realtime"),
    "kinematic-converged": ("kinematic-bicycle", "converged"),
    "scp": ("double-integrator", "scp"),
    "qss-tracker": ("path", "qss"),
}


CONTROLLERS = ("stanley", "paper")  # the first is the default


class UnknownPlannerError(ValueError):
    """A planner or controller name the command line does not know."""


def make_controller(
    name: str, vehicle: VehicleParams, mu: float, period: float, friction_cap: bool = True
) -> LowLevelController:
    """A low-level controller by name: ``stanley`` (:mod:`controllers.stanley`) or ``paper``
    (the paper's look-ahead PID, :mod:`controllers.paper_pid`); ``friction_cap`` as
    :class:`controllers.speed_loop.SpeedLoopGains`."""
    from controllers.paper_pid import PaperController
    from controllers.speed_loop import SpeedLoopGains
    from controllers.stanley import StanleyController

    speed = SpeedLoopGains(friction_cap=friction_cap)
    if name == "stanley":
        return StanleyController(vehicle, mu=mu, period=period, speed=speed)
    if name == "paper":
        return PaperController(vehicle, mu=mu, period=period, speed=speed)
    raise UnknownPlannerError(f"unknown controller {name!r}; available: {', '.join(CONTROLLERS)}")


def make_planner(
    name: str,
    envelope: AccelerationEnvelope,
    horizon: HorizonConfig | None = None,
    scenario=None,
    stage_speed_bounds: bool = True,
    stall_escape: bool = True,
) -> Planner:
    """A planner by its command-line name; ``qss-tracker`` needs the scenario (its path).
    ``stage_speed_bounds`` turns on the per-stage v_max of the MPC planners (pitfall 4);
    ``stall_escape`` wraps them in :class:`nearlimit.escape.StallEscape`."""
    if name not in AVAILABLE:
        raise UnknownPlannerError(f"unknown planner {name!r}; available: {', '.join(AVAILABLE)}")
    if name == "qss-tracker":
        if scenario is None:
            raise UnknownPlannerError(
                "planner 'qss-tracker' needs the scenario (it follows the reference path itself)"
            )
        from planner_qss import QssTracker

        return QssTracker(scenario.path, envelope.scaled(scenario.mu), name=name)
    if name == "scp":
        from planner_convex import ScpPlanner, ScpSettings

        settings = ScpSettings(stage_speed_bounds=stage_speed_bounds)
        planner = ScpPlanner(gamma=envelope.gamma, horizon=horizon, settings=settings, name=name)
    else:
        from planner_nlp import NlpPlanner, NlpSettings

        model, mode = AVAILABLE[name]
        settings = NlpSettings(stage_speed_bounds=stage_speed_bounds)
        planner = NlpPlanner(
            model=model,
            mode=mode,
            gamma=envelope.gamma,
            horizon=horizon,
            settings=settings,
            name=name,
        )
    if stall_escape:
        from nearlimit.escape import StallEscape

        return StallEscape(planner)
    return planner
