"""The CommonRoad reactive planner (Werling et al. 2010's sampling in a Frenet frame,
``commonroad-reactive-planner``) behind the project's planner contract: the obstacle baseline.

Holds: ``planner`` (:class:`ReactivePlanner`, a :class:`nearlimit.planning.Planner`),
``settings`` (:class:`ReactiveSettings`, :class:`ReactiveCostWeights`: its configuration for our
car), ``limits`` (the envelope and QSS checks and the cost of a sample), ``scene`` (the
reference, obstacles and road as CommonRoad objects), ``frame`` (the local frame it plans in),
``extra`` (whether the optional ``[commonroad]`` packages import). The CommonRoad packages are
imported only when a planner is built: without them the project runs and building one raises
:class:`CommonRoadMissingError` naming what to install.

May import: nearlimit, numerics (and, imported lazily, the CommonRoad packages).
"""

from planner_reactive.extra import CommonRoadMissingError, missing_packages
from planner_reactive.planner import ReactivePlanner
from planner_reactive.settings import ReactiveCostWeights, ReactiveSettings

__all__ = [
    "CommonRoadMissingError",
    "ReactiveCostWeights",
    "ReactivePlanner",
    "ReactiveSettings",
    "missing_packages",
]
