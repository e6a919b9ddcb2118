"""nearlimit: trajectory planning near the limits of tire grip (Altche et al. 2017).

This package is the planning core every planner shares: the contracts (``planning``:
``PlanRequest``, ``Plan``, the ``Planner`` protocol), the planning models (``models``),
reference paths (``path``) and their fits (``reference``), obstacles and their parabolas
(``obstacles``, ``stage_obstacles``), the acceleration envelope (``envelope``, ``data/``),
the paper's Algorithm 1 (``horizon``), the QSS speed profile (``qss``), fallback plans
(``fallback``) and the stall escape (``escape``). It knows nothing of the simulated car.

May import: numerics.
"""

__version__ = "0.1.0"
