"""Planners by name, as the command line and the experiments know them (DESIGN.md)."""

from __future__ import annotations

from nearlimit.envelope import AccelerationEnvelope
from nearlimit.horizon import HorizonConfig
from nearlimit.planning import Planner

AVAILABLE = {
    "nlp": ("double-integrator", "realtime"),
    "nlp-converged": ("double-integrator", "converged"),
    "kinematic": ("kinematic-bicycle", "realtime"),
    "kinematic-converged": ("kinematic-bicycle", "converged"),
    "scp": ("double-integrator", "scp"),
    "qss-tracker": ("path", "qss"),
}


class UnknownPlannerError(ValueError):
    """A planner name the command line does not know."""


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
