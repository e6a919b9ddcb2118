"""Closed-loop runs logged to Rerun (rerun-sdk 0.41): an observer and the viewer's blueprint."""

from rerun_logging.observer import RerunObserver, default_blueprint

__all__ = ["RerunObserver", "default_blueprint"]
