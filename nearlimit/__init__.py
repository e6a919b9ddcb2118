"""nearlimit: trajectory planning near the limits of tire grip (Altche et al. 2017).

This package is the planning core every planner shares: the contracts (``planning``:
``PlanRequest``, ``Plan``, the ``Planner`` protocol), the planning models (``models``),
reference paths (``path``) and their fits (``reference``), obstacles and their parabolas
(``obstacles``, ``stage_obstacles``), the car as the planners see it (``car``), the cost's
weights (``cost``), the acceleration envelope (``envelope``, ``data/``), the paper's
Algorithm 1 (``horizon``), the road corridor (``corridor``), swerve-aware parabolas
(``swerve``), the QSS speed profile (``qss``), fallback plans (``fallback``), the stall escape
(``escape``), the plan check (``plan_check``) and the safety guard (``guard``). It knows
nothing of the simulated car.

May import: numerics.
"""

__version__ = "0.1.0"
