"""The QSS-tracker baseline planner: the QSS profile x 0.95 along the reference path itself.

Holds: ``tracker`` (:class:`QssTracker`, a :class:`nearlimit.planning.Planner` that ignores
obstacles).

May import: nearlimit, numerics.
"""

from planner_qss.tracker import QssTracker

__all__ = ["QssTracker"]
