"""Planners and low-level controllers by name, as the command line and the experiments know
them (DESIGN.md)."""

from __future__ import annotations

from nearlimit.envelope import AccelerationEnvelope
from nearlimit.horizon import HorizonConfig
from nearlimit.planning import Planner
from sim.controller import PaperController
from sim.stanley import StanleyController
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


def make_controller(name: str, vehicle: VehicleParams, mu: float, period: float):
    """A low-level controller by name: ``stanley`` (:mod:`sim.stanley`) or ``paper``
    (the paper's look-ahead PID, :mod:`sim.controller`)."""
    if name == "stanley":
        return StanleyController(vehicle, mu=mu, period=period)
    if name == "paper":
        return PaperController(vehicle, mu=mu, period=period)
    raise UnknownPlannerError(f"unknown controller {name!r}; available: {', '.join(CONTROLLERS)}")


def make_planner(
    name: str, envelope: AccelerationEnvelope, horizon: HorizonConfig | None = None, scenario=None
) -> Planner:
    """A planner by its command-line name; ``qss-tracker`` needs the scenario (its path)."""
    if name not in AVAILABLE:
        raise UnknownPlannerError(f"unknown planner {name!r}; available: {', '.join(AVAILABLE)}")
    if name == "qss-tracker":
        if scenario is None:
            raise UnknownPlannerError(
                "planner 'qss-tracker' needs the scenario (it follows the reference path itself)"
            )
        from nearlimit.qss import QssTracker

        return QssTracker(scenario.path, envelope.scaled(scenario.mu), name=name)
    if name == "scp":
        from planner_convex import ScpPlanner

        return ScpPlanner(gamma=envelope.gamma, horizon=horizon, name=name)
    from planner_nlp import NlpPlanner

    model, mode = AVAILABLE[name]
    return NlpPlanner(model=model, mode=mode, gamma=envelope.gamma, horizon=horizon, name=name)
