"""The ``nearlimit`` argument parser: every command family's sub-commands, in the order of
``nearlimit --help``."""

from __future__ import annotations

import argparse

from experiments.cli import ablation, bench, envelope, limit, run, scenario, sweep

DESCRIPTION = "The ``nearlimit`` command line."


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``nearlimit``; each command's ``func`` runs it and returns the exit code."""
    parser = argparse.ArgumentParser(prog="nearlimit", description=DESCRIPTION)
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", required=True)
    for family in (run, ablation, bench, envelope, sweep, limit, scenario):
        family.add_commands(sub)
    return parser
