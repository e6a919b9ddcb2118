"""The exact nonlinear MPC of the paper (CasADi): double integrator and kinematic bicycle."""

from planner_nlp.planner import NlpPlanner, NlpSettings
from planner_nlp.problem import MpcWeights

__all__ = ["MpcWeights", "NlpPlanner", "NlpSettings"]
