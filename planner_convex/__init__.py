"""Sequential convex programming for the paper's MPC: SOCPs solved by Clarabel via CVXPY."""

from planner_convex.planner import ScpPlanner, ScpSettings

__all__ = ["ScpPlanner", "ScpSettings"]
