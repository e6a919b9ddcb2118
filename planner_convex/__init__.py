"""Sequential convex programming for the paper's MPC: SOCPs solved by Clarabel via CVXPY.

Holds: ``linearize`` (the linearizations about a trajectory, the rollout), ``subproblem`` (the
convex subproblem, compiled once by CVXPY and re-solved by one Clarabel solver updated in place),
``planner`` (:class:`ScpPlanner`).

May import: nearlimit, numerics.
"""

from planner_convex.planner import ScpPlanner, ScpSettings

__all__ = ["ScpPlanner", "ScpSettings"]
