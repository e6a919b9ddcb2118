"""Planners by name, as the command line and the experiments know them (docs/design.md
"Planner interface"); the low-level controllers by name are in :mod:`controllers.by_name`."""

from __future__ import annotations

from closed_loop.car import car_geometry
from nearlimit.car import CarGeometry
from nearlimit.envelope import AccelerationEnvelope
from nearlimit.horizon import HorizonConfig
from nearlimit.planning import Planner
from sim.vehicle import VehicleParams

AVAILABLE = {  # name -> (the paper's model, how it is solved); with point_mass (the default)
    # the double integrator is planned as the point mass (make_bare_planner)
    "nlp": ("double-integrator", "realtime"),
    "nlp-converged": ("double-integrator", "converged"),
    "kinematic": ("kinematic-bicycle", "realtime"),
    "kinematic-converged": ("kinematic-bicycle", "converged"),
    "scp": ("double-integrator", "scp"),
    "qss-tracker": ("path", "qss"),
    "reactive": ("frenet", "commonroad"),  # needs the [commonroad] extra (planner_reactive)
}
SCENARIO_PLANNERS = ("qss-tracker", "reactive")  # built from the scenario's path in
# milliseconds, each run anew: no bare planner to reuse (make_bare_planner is for the MPCs)
COMPARED = ("nlp", "scp", "kinematic", "qss-tracker")  # nearlimit compare's planners, and
# reactive when the CommonRoad packages are installed (compared_planners)


def compared_planners() -> list[str]:
    """The planners ``nearlimit compare`` runs by default: :data:`COMPARED`, and ``reactive``
    when the ``[commonroad]`` extra is installed."""
    from planner_reactive.extra import missing_packages

    return [*COMPARED, *(() if missing_packages() else ("reactive",))]


class UnknownPlannerError(ValueError):
    """A planner name the command line does not know, or one it cannot build here."""


def make_planner(
    name: str,
    envelope: AccelerationEnvelope,
    horizon: HorizonConfig | None = None,
    scenario=None,
    stage_speed_bounds: bool = True,
    stall_escape: bool = True,
    car: CarGeometry | None = None,
    safety_guard: bool = True,
    bare: Planner | None = None,
    point_mass: bool = True,
) -> Planner:
    """A planner by its command-line name; ``qss-tracker`` and ``reactive`` need the scenario
    (its path; reactive also its road's half width). ``point_mass``: nlp and scp plan with
    the point mass in its velocity frame instead of eq. (7) (docs/design.md, pitfall 29).
    ``stage_speed_bounds`` turns on the per-stage v_max of the MPC planners (pitfall 4);
    ``stall_escape`` wraps them in :class:`nearlimit.escape.StallEscape`; ``car`` is the car
    the planners see (the bicycle's geometry, the road corridor's inset, the guard's footprint;
    default: the simulated car's); ``safety_guard`` wraps them in
    :class:`nearlimit.guard.SafetyGuard` (needs the scenario: its path and half width).
    ``bare``: the MPC :func:`make_bare_planner` built before with the same name, envelope,
    horizon, stage speed bounds and car, wrapped here instead of building a new one (a sweep
    reuses it from run to run: the closed loop resets it at the start of each).
    ``reactive`` (:class:`planner_reactive.ReactivePlanner`) is wrapped in the safety guard as
    the MPCs are (measured without it: one unsafe plan driven in 13 runs), not in the stall
    escape: it samples afresh at every request, there is no warm start to escape from
    (docs/design.md "The CommonRoad reactive planner")."""
    if name not in AVAILABLE:
        raise UnknownPlannerError(f"unknown planner {name!r}; available: {', '.join(AVAILABLE)}")
    if scenario is None and (name in SCENARIO_PLANNERS or safety_guard):
        raise UnknownPlannerError(
            f"planner {name!r} needs the scenario: the qss-tracker and the reactive planner "
            "follow its path, the safety guard checks plans against its road (pass "
            "safety_guard=False for a bare MPC)"
        )
    car = car or car_geometry(VehicleParams())
    if name == "qss-tracker":
        from planner_qss import QssTracker

        return QssTracker(scenario.path, envelope.scaled(scenario.mu), name=name)
    if name == "reactive":
        planner = _reactive_planner(scenario, car)
    else:
        planner = bare or make_bare_planner(
            name, envelope, horizon, stage_speed_bounds, car, point_mass
        )
    if stall_escape and name != "reactive":
        from nearlimit.escape import StallEscape

        planner = StallEscape(planner)
    if safety_guard:
        from nearlimit.guard import SafetyGuard

        planner = SafetyGuard(planner, scenario.path, scenario.half_width, car)
    return planner


def _reactive_planner(scenario, car: CarGeometry) -> Planner:
    """The CommonRoad reactive planner on the scenario's path and road, for ``car`` and the
    plant's steering rate; :class:`UnknownPlannerError` naming what to install without the
    ``[commonroad]`` extra."""
    from planner_reactive import CommonRoadMissingError, ReactivePlanner, ReactiveSettings

    settings = ReactiveSettings(max_steer_rate=VehicleParams().max_steer_rate)
    try:
        return ReactivePlanner(scenario.path, scenario.half_width, car, settings, name="reactive")
    except CommonRoadMissingError as err:
        raise UnknownPlannerError(f"planner 'reactive': {err}") from None


def make_bare_planner(
    name: str,
    envelope: AccelerationEnvelope,
    horizon: HorizonConfig | None,
    stage_speed_bounds: bool,
    car: CarGeometry,
    point_mass: bool = True,
) -> Planner:
    """The MPC behind an MPC planner's name (not ``qss-tracker``), unwrapped: the solver built
    once (the CasADi build, the CVXPY compile). It depends on the envelope only through its
    gamma (each request carries the envelope scaled to its mu), not on the scenario.
    ``point_mass``: the double integrator's planners plan with the point mass."""
    if name in SCENARIO_PLANNERS:
        raise UnknownPlannerError(
            f"planner {name!r} is built from the scenario (make_planner): it has no bare MPC"
        )
    model, mode = AVAILABLE[name]
    if point_mass and model == "double-integrator":
        model = "point-mass"
    if mode == "scp":
        from planner_convex import ScpPlanner, ScpSettings

        settings = ScpSettings(stage_speed_bounds=stage_speed_bounds, car=car)
        return ScpPlanner(
            gamma=envelope.gamma, horizon=horizon, settings=settings, name=name, model=model
        )
    from planner_nlp import NlpPlanner, NlpSettings

    settings = NlpSettings(stage_speed_bounds=stage_speed_bounds, car=car)
    return NlpPlanner(
        model=model,
        mode=mode,
        gamma=envelope.gamma,
        horizon=horizon,
        settings=settings,
        name=name,
    )
