"""Closed-loop runs logged to Rerun (rerun-sdk 0.41): an observer and the viewer's blueprint.

Holds: ``observer`` (:class:`RerunObserver`, every step of a run; the default blueprint) and
``recording`` (a recording to a file or a spawned viewer, as the command line opens it).

May import: closed_loop, controllers, sim, nearlimit, numerics.
"""

from rerun_logging.observer import RerunObserver, default_blueprint

__all__ = ["RerunObserver", "default_blueprint"]
