"""Sequential convex programming for the paper's MPC: SOCPs solved by Clarabel via CVXPY.

Holds: ``linearize`` (the linearizations about a trajectory), ``planner`` (:class:`ScpPlanner`).

May import: nearlimit, numerics.
"""

from planner_convex.planner import ScpPlanner, ScpSettings

__all__ = ["ScpPlanner", "ScpSettings"]
