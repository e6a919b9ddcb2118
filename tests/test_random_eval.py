"""Planners on random scenarios (experiments.random_eval, `nearlimit scenario evaluate`)."""

from __future__ import annotations

import argparse

import pytest

from experiments.cli import _seeds
from experiments.random_eval import Cell, planner_table, run_cell, runs_table


def test_an_unguarded_planner_is_not_clean_and_a_failing_cell_is_a_row():
    tracker = run_cell(Cell(3, False, 1.0, "qss-tracker"))
    # The qss-tracker ignores obstacles: it finishes, hits them, and drives unsafe plans.
    assert tracker.end_reason == "finished" and tracker.collisions > 0
    assert tracker.unsafe_plans_driven > 0 and not tracker.clean
    # It follows 0.95 of the clear-road QSS profile: a little under the QSS mean speed.
    assert 0.9 < tracker.speed_ratio_to_qss < 1.0
    broken = run_cell(Cell(3, False, 1.0, "no-such-planner"))
    assert broken.end_reason == "error" and "unknown planner" in broken.message
    runs, planners = runs_table([tracker, broken]), planner_table([tracker, broken])
    assert "unknown planner" in runs
    row = next(line for line in planners.splitlines() if line.startswith("qss-tracker"))
    assert row.split()[2:5] == ["1", "0", "1"]  # runs, clean, finished


def test_seed_ranges():
    assert _seeds("1-3,7") == [1, 2, 3, 7]
    for bad in ("a-b", "-2", ""):
        with pytest.raises(argparse.ArgumentTypeError):
            _seeds(bad)


@pytest.mark.parametrize(
    "args",
    [["--mu", "0"], ["--mu", "3"], ["--planners", "no-such-planner"], ["--workers", "0"]],
)
def test_evaluate_refuses_bad_options_with_a_message(args, capsys):
    from experiments.cli import main

    with pytest.raises(SystemExit) as stop:
        main(["scenario", "evaluate", "1", *args])
    assert stop.value.code == 2
    assert f"argument {args[0]}" in capsys.readouterr().err
