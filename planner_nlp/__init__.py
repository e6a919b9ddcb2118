"""The exact nonlinear MPC of the paper (CasADi): double integrator and kinematic bicycle.

Holds: ``problem`` (the transcription), ``sqp`` (the real-time Gauss-Newton SQP), ``planner``
(:class:`NlpPlanner`).

May import: nearlimit, numerics.
"""

from planner_nlp.planner import NlpPlanner, NlpSettings

__all__ = ["NlpPlanner", "NlpSettings"]
