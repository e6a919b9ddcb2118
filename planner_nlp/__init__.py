"""The exact nonlinear MPC of the paper (CasADi): double integrator and kinematic bicycle.

Holds: ``problem`` (the transcription: one stage's terms, the whole NLP), ``stage`` (the stages
with each one's reference piece as parameters: the real-time SQP's functions), ``compiled``
(those functions as C, compiled once and cached), ``sqp`` (the real-time Gauss-Newton SQP),
``planner`` (:class:`NlpPlanner`).

May import: nearlimit, numerics.
"""

from planner_nlp.planner import NlpPlanner, NlpSettings

__all__ = ["NlpPlanner", "NlpSettings"]
