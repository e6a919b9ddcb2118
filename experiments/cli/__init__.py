"""The ``nearlimit`` command line (the ``nearlimit`` script runs :func:`main`).

A module per command family: ``run`` (``run`` and ``compare``), ``ablation``, ``bench``,
``envelope``, ``sweep``, ``limit`` and ``scenario``, each with its sub-commands' options;
``parser`` puts them together. What they share: ``options`` (argument types),
``run_options`` (a closed-loop run's options), ``loop`` (one closed loop with its progress
bar and recording) and ``cluster`` (where a sweep's cells run).
"""

from __future__ import annotations

import logging
import sys

from experiments.cli.parser import build_parser

__all__ = ["build_parser", "main"]


def main(argv: list[str] | None = None) -> int:
    """Run ``nearlimit`` on ``argv`` (default: the command line); the exit code: 0, 2 for an
    input error (printed as ``nearlimit: ...``), 130 for an interrupted sweep."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    from controllers.by_name import UnknownControllerError
    from experiments.planners import UnknownPlannerError
    from experiments.scenario import ScenarioError
    from experiments.sweep_file import SweepError
    from limit.ggv import GGVError
    from nearlimit.envelope import EnvelopeError

    try:
        return int(args.func(args) or 0)
    except (
        ScenarioError,
        UnknownPlannerError,
        UnknownControllerError,
        EnvelopeError,
        SweepError,
        GGVError,
    ) as err:
        print(f"nearlimit: {err}", file=sys.stderr)
        return 2
