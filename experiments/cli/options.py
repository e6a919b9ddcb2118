"""Argument types of the ``nearlimit`` options: each parses one value, or raises argparse's
error naming it."""

from __future__ import annotations

import argparse


def friction(text: str) -> float:
    """A road friction in (0, 2], as a scenario's own mu."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not 0 < value <= 2.0:
        raise argparse.ArgumentTypeError(f"must be a road friction in (0, 2], got {value}")
    return value


def replan_period(text: str) -> float:
    """A replanning period in s, as the closed loop accepts it (a positive whole number of
    controller periods)."""
    from closed_loop.runner import RunConfig

    try:
        value = float(text)
        RunConfig(replan_period=value)
    except ValueError as err:
        raise argparse.ArgumentTypeError(
            str(err) if "period" in str(err) else f"must be a number, got {text!r}"
        ) from None
    return value


def latency(text: str) -> float | str:
    """A planning latency: seconds >= 0, or ``measured`` (closed_loop.latency)."""
    from closed_loop.latency import MEASURED
    from closed_loop.runner import RunConfig

    if text == MEASURED:
        return MEASURED
    try:
        value = float(text)
        RunConfig(latency=value)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be a number of seconds >= 0 or {MEASURED!r}, got {text!r}"
        ) from None
    return value


def _whole_number(text: str, minimum: int) -> int:
    """``text`` as a whole number >= ``minimum``, else argparse's error naming the value."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {value}")
    return value


def workers(text: str) -> int:
    """A number of worker processes, >= 1."""
    return _whole_number(text, 1)


def seed(text: str) -> int:
    """A random seed, >= 0."""
    return _whole_number(text, 0)


def seeds(text: str) -> list[int]:
    """Seeds as "1-50", "3" or "1,4,9"."""
    from experiments.sweep_file import parse_seeds

    try:
        return parse_seeds(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
